//! The `[bridge]` table of a fleet file: links with their signing, the bridge's settings with
//! their documented defaults, and the replanning tiers; every error names the file, the
//! `[bridge]` entry and the reason.

use std::path::Path;

use serde::Deserialize;

use super::{
    ScenarioError, DEFAULT_ARM_RETRY_S, DEFAULT_ARM_TIMEOUT_S, DEFAULT_MAX_FENCE_VERTICES,
    DEFAULT_STARTUP_TIMEOUT_S, MAX_BRIDGE_VALUE,
};
use crate::fleet::{BridgeSettings, LinkConfig, OnFinish, DEFAULT_BRIDGE_SYSTEM_ID};
use crate::link::LinkAddress;
use crate::mavlink::signing::SigningKey;
use crate::plan::replan::{ReplanConfig, Tier, TierPolicy};

/// A `[bridge] links` entry: an address, or a table with its own signing.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub(super) enum LinkDoc {
    Address(String),
    Table(LinkTableDoc),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct LinkTableDoc {
    address: String,
    signing: Option<String>,
    signing_key_file: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BridgeDoc {
    links: Vec<LinkDoc>,
    signing: Option<String>,
    signing_key_file: Option<String>,
    system_id: Option<i64>,
    heartbeat_timeout_s: Option<f64>,
    unheard_flight_s: Option<f64>,
    withhold_s: Option<f64>,
    startup_timeout_s: Option<f64>,
    altitude_m: Option<f64>,
    on_finish: Option<String>,
    start: Option<bool>,
    upload_fence: Option<bool>,
    step_timeout_s: Option<f64>,
    retries: Option<i64>,
    target_type: Option<String>,
    accept_unknown: Option<String>,
    operators: Option<Vec<i64>>,
    operator_may_clear: Option<bool>,
    max_fence_vertices: Option<i64>,
    link_stats_s: Option<f64>,
    attempts: Option<i64>,
    backoff_s: Option<f64>,
    arm_timeout_s: Option<f64>,
    arm_retry_s: Option<f64>,
    tlog: Option<String>,
    state: Option<String>,
    replan: Option<String>,
    replan_budget_s: Option<f64>,
    replan_min_gain: Option<f64>,
    replan_subteam: Option<i64>,
    replan_subteam_share: Option<f64>,
}

/// The `[bridge] links` entries with their signing: a table's `signing`/`signing_key_file`,
/// else the `[bridge]` ones, else off. A key file is read relative to the fleet file.
fn link_configs(b: &BridgeDoc, path: &Path) -> Result<Vec<LinkConfig>, ScenarioError> {
    if b.links.is_empty() {
        return Err(ScenarioError::Invalid {
            path: path.to_owned(),
            entry: "[bridge] links".into(),
            reason: "at least one link is needed".into(),
        });
    }
    let mut links = Vec::new();
    for (k, l) in b.links.iter().enumerate() {
        let invalid = |reason: String| ScenarioError::Invalid {
            path: path.to_owned(),
            entry: format!("[bridge] links[{k}]"),
            reason,
        };
        let (address, signing, key_file) = match l {
            LinkDoc::Address(a) => (a, &b.signing, &b.signing_key_file),
            LinkDoc::Table(t) => (
                &t.address,
                if t.signing.is_some() {
                    &t.signing
                } else {
                    &b.signing
                },
                if t.signing_key_file.is_some() {
                    &t.signing_key_file
                } else {
                    &b.signing_key_file
                },
            ),
        };
        let address = LinkAddress::parse(address).map_err(|e| invalid(e.to_string()))?;
        let required = match signing.as_deref().unwrap_or("off") {
            "off" => {
                links.push(LinkConfig::plain(address));
                continue;
            }
            "sign" => false,
            "required" => true,
            other => {
                return Err(invalid(format!(
                    "signing must be off, sign or required, got \"{other}\""
                )))
            }
        };
        let Some(file) = key_file else {
            return Err(invalid("signing needs signing_key_file".into()));
        };
        let key_path = path.parent().unwrap_or(Path::new("")).join(file);
        let text = std::fs::read_to_string(&key_path)
            .map_err(|e| invalid(format!("signing_key_file {}: {e}", key_path.display())))?;
        let key = SigningKey::parse(&text)
            .map_err(|e| invalid(format!("signing_key_file {}: {e}", key_path.display())))?;
        links.push(LinkConfig {
            address,
            signing: Some(crate::link::LinkSigning { key, required }),
        });
    }
    Ok(links)
}

pub(super) fn bridge_settings(b: BridgeDoc, path: &Path) -> Result<BridgeSettings, ScenarioError> {
    let invalid = |key: &str, reason: String| ScenarioError::Invalid {
        path: path.to_owned(),
        entry: format!("[bridge] {key}"),
        reason,
    };
    let positive = |key: &str, x: Option<f64>, default: f64| -> Result<f64, ScenarioError> {
        // Bounded too: these become durations and distances, and a `1e300` must be refused
        // here rather than overflow a `Duration` later.
        match x.unwrap_or(default) {
            v if v.is_finite() && v > 0.0 && v <= MAX_BRIDGE_VALUE => Ok(v),
            v => Err(invalid(
                key,
                format!("must be a number in (0, {MAX_BRIDGE_VALUE}], got {v}"),
            )),
        }
    };
    let non_negative = |key: &str, x: Option<f64>, default: f64| -> Result<f64, ScenarioError> {
        match x.unwrap_or(default) {
            v if v.is_finite() && (0.0..=MAX_BRIDGE_VALUE).contains(&v) => Ok(v),
            v => Err(invalid(
                key,
                format!("must be a number in [0, {MAX_BRIDGE_VALUE}], got {v}"),
            )),
        }
    };
    let links = link_configs(&b, path)?;
    let replan = replan_config(&b, &invalid, &positive)?;
    let system_id = match b.system_id.unwrap_or(i64::from(DEFAULT_BRIDGE_SYSTEM_ID)) {
        id if (1..=255).contains(&id) => id as u8,
        id => return Err(invalid("system_id", format!("must be 1..255, got {id}"))),
    };
    let on_finish = match b.on_finish.as_deref().unwrap_or("rtl") {
        "rtl" => OnFinish::Rtl,
        "loiter" => OnFinish::Loiter,
        "land" => OnFinish::Land,
        other => {
            return Err(invalid(
                "on_finish",
                format!("must be rtl, loiter or land, got \"{other}\""),
            ))
        }
    };
    let retries = match b.retries.unwrap_or(5) {
        r if (0..=100).contains(&r) => r as u32,
        r => return Err(invalid("retries", format!("must be 0..100, got {r}"))),
    };
    Ok(BridgeSettings {
        links,
        system_id,
        heartbeat_timeout_s: positive("heartbeat_timeout_s", b.heartbeat_timeout_s, 3.0)?,
        unheard_flight_s: non_negative("unheard_flight_s", b.unheard_flight_s, 5.0)?,
        withhold_s: non_negative("withhold_s", b.withhold_s, 30.0)?,
        startup_timeout_s: positive(
            "startup_timeout_s",
            b.startup_timeout_s,
            DEFAULT_STARTUP_TIMEOUT_S,
        )?,
        altitude_m: positive("altitude_m", b.altitude_m, 30.0)?,
        on_finish,
        start: b.start.unwrap_or(true),
        upload_fence: b.upload_fence.unwrap_or(true),
        step_timeout_s: positive("step_timeout_s", b.step_timeout_s, 1.5)?,
        retries,
        target_type: b.target_type,
        accept_unknown: b.accept_unknown,
        operators: operators(b.operators.unwrap_or_default())
            .map_err(|reason| invalid("operators", reason))?,
        operator_may_clear: b.operator_may_clear.unwrap_or(false),
        link_stats_s: positive("link_stats_s", b.link_stats_s, 10.0)?,
        max_fence_vertices: match b.max_fence_vertices.unwrap_or(DEFAULT_MAX_FENCE_VERTICES) {
            n if (3..=u16::MAX as i64).contains(&n) => n as usize,
            n => {
                return Err(invalid(
                    "max_fence_vertices",
                    format!("must be 3..65535, got {n}"),
                ))
            }
        },
        attempts: match b.attempts.unwrap_or(8) {
            a if (1..=1000).contains(&a) => a as u32,
            a => return Err(invalid("attempts", format!("must be 1..1000, got {a}"))),
        },
        backoff_s: positive("backoff_s", b.backoff_s, 0.5)?,
        arm_timeout_s: positive("arm_timeout_s", b.arm_timeout_s, DEFAULT_ARM_TIMEOUT_S)?,
        arm_retry_s: positive("arm_retry_s", b.arm_retry_s, DEFAULT_ARM_RETRY_S)?,
        replan,
        tlog: b.tlog.map(|f| crate::io::import::relative_to(path, &f)),
        state: b.state.map(|f| crate::io::import::relative_to(path, &f)),
    })
}

/// `[bridge] operators`: system ids 1..255.
fn operators(ids: Vec<i64>) -> Result<Vec<u8>, String> {
    ids.into_iter()
        .map(|id| match id {
            1..=255 => Ok(id as u8),
            _ => Err(format!("system ids are 1..255, got {id}")),
        })
        .collect()
}

/// Reads a positive bounded number of `[bridge]` with its default (`bridge_settings`).
type PositiveCheck<'a> = dyn Fn(&str, Option<f64>, f64) -> Result<f64, ScenarioError> + 'a;

/// `[bridge] replan`, `replan_budget_s`, `replan_min_gain`, `replan_subteam`,
/// `replan_subteam_share`.
fn replan_config(
    b: &BridgeDoc,
    invalid: &dyn Fn(&str, String) -> ScenarioError,
    positive: &PositiveCheck<'_>,
) -> Result<ReplanConfig, ScenarioError> {
    let defaults = ReplanConfig::default();
    let policy = match b.replan.as_deref().unwrap_or("auto") {
        "auto" => TierPolicy::Auto,
        "local" => TierPolicy::Only(Tier::Local),
        "subteam" => TierPolicy::Only(Tier::SubTeam),
        "full" => TierPolicy::Only(Tier::Full),
        other => {
            return Err(invalid(
                "replan",
                format!("must be auto, local, subteam or full, got \"{other}\""),
            ))
        }
    };
    let min_gain = match b.replan_min_gain.unwrap_or(defaults.min_gain) {
        g if (0.0..1.0).contains(&g) => g,
        g => {
            return Err(invalid(
                "replan_min_gain",
                format!("must be a fraction in [0, 1), got {g}"),
            ))
        }
    };
    let subteam_size = match b.replan_subteam.unwrap_or(defaults.subteam_size as i64) {
        n if (1..=1000).contains(&n) => n as usize,
        n => {
            return Err(invalid(
                "replan_subteam",
                format!("must be 1..1000, got {n}"),
            ))
        }
    };
    let subteam_share = match b.replan_subteam_share.unwrap_or(defaults.subteam_share) {
        f if f > 0.0 && f <= 1.0 => f,
        f => {
            return Err(invalid(
                "replan_subteam_share",
                format!("must be a fraction in (0, 1], got {f}"),
            ))
        }
    };
    Ok(ReplanConfig {
        policy,
        budget_s: positive("replan_budget_s", b.replan_budget_s, defaults.budget_s)?,
        min_gain,
        subteam_size,
        subteam_share,
    })
}
