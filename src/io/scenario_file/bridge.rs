//! The `[bridge]` table of a fleet file: links with their names and signing, the bridge's settings with
//! the defaults of `defaults.rs`, and the replanning tiers; every error names the file, the
//! `[bridge]` entry and the reason.

use std::path::Path;

use serde::Deserialize;

use super::defaults::{
    DEFAULT_ALTITUDE_M, DEFAULT_ARM_RETRY_S, DEFAULT_ARM_TIMEOUT_S, DEFAULT_ATTEMPTS,
    DEFAULT_BACKOFF_S, DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_LINK_STATS_S,
    DEFAULT_MAX_FENCE_VERTICES, DEFAULT_ON_FINISH, DEFAULT_OPERATOR_MAY_CLEAR, DEFAULT_REPLAN,
    DEFAULT_REPLAN_SETTLE_S, DEFAULT_RETRIES, DEFAULT_SIGNING, DEFAULT_START,
    DEFAULT_STARTUP_TIMEOUT_S, DEFAULT_STEP_TIMEOUT_S, DEFAULT_UNHEARD_FLIGHT_S,
    DEFAULT_UPLOAD_FENCE, DEFAULT_WITHHOLD_S, DEFAULT_WITHHOLD_UNTIL, MAX_BRIDGE_VALUE,
};
use super::ScenarioError;
use crate::fleet::{BridgeSettings, LinkConfig, OnFinish, WithholdUntil, DEFAULT_BRIDGE_SYSTEM_ID};
use crate::io::config_files;
use crate::link::LinkAddress;
use crate::plan::replan::{ReplanConfig, Tier, TierPolicy};

/// A `[bridge] links` entry: an address, or a table with its own name and signing.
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
    name: Option<String>,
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
    withhold_until: Option<String>,
    replan_settle_s: Option<f64>,
    startup_plan_s: Option<f64>,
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

/// The `[bridge] links` entries with their names (unique, not empty) and signing: a table's
/// `signing`/`signing_key_file`, else the `[bridge]` ones, else off. A key file is read
/// relative to the fleet file.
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
        let name = match l {
            LinkDoc::Table(t) => t.name.clone(),
            LinkDoc::Address(_) => None,
        };
        check_link_name(name.as_deref(), &links).map_err(invalid)?;
        let required = match signing.as_deref().unwrap_or(DEFAULT_SIGNING) {
            "off" => {
                links.push(LinkConfig {
                    name,
                    ..LinkConfig::plain(address)
                });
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
        let key =
            config_files::signing_key(&config_files::relative_to(path, file)).map_err(invalid)?;
        links.push(LinkConfig {
            address,
            name,
            signing: Some(crate::link::LinkSigning { key, required }),
        });
    }
    Ok(links)
}

/// A link's `name`: not empty, and no earlier link's.
fn check_link_name(name: Option<&str>, earlier: &[LinkConfig]) -> Result<(), String> {
    let Some(name) = name else { return Ok(()) };
    if name.trim().is_empty() {
        return Err("name must not be empty".into());
    }
    match earlier.iter().position(|l| l.name.as_deref() == Some(name)) {
        Some(k) => Err(format!("duplicate link name \"{name}\" (also links[{k}])")),
        None => Ok(()),
    }
}

/// The checks of `[bridge]` values with their defaults; every error names the file and the key.
struct Keys<'a> {
    path: &'a Path,
}

impl Keys<'_> {
    fn invalid(&self, key: &str, reason: String) -> ScenarioError {
        ScenarioError::Invalid {
            path: self.path.to_owned(),
            entry: format!("[bridge] {key}"),
            reason,
        }
    }

    /// A number in (0, [`MAX_BRIDGE_VALUE`]]. Bounded too: these become durations and
    /// distances, and a `1e300` must be refused here rather than overflow a `Duration` later.
    fn positive(&self, key: &str, x: Option<f64>, default: f64) -> Result<f64, ScenarioError> {
        match x.unwrap_or(default) {
            v if v.is_finite() && v > 0.0 && v <= MAX_BRIDGE_VALUE => Ok(v),
            v => Err(self.invalid(
                key,
                format!("must be a number in (0, {MAX_BRIDGE_VALUE}], got {v}"),
            )),
        }
    }

    /// A number in [0, [`MAX_BRIDGE_VALUE`]] (0 turns the behaviour off).
    fn non_negative(&self, key: &str, x: Option<f64>, default: f64) -> Result<f64, ScenarioError> {
        match x.unwrap_or(default) {
            v if v.is_finite() && (0.0..=MAX_BRIDGE_VALUE).contains(&v) => Ok(v),
            v => Err(self.invalid(
                key,
                format!("must be a number in [0, {MAX_BRIDGE_VALUE}], got {v}"),
            )),
        }
    }

    /// An integer in `lo..=hi`.
    fn within(
        &self,
        key: &str,
        x: Option<i64>,
        default: i64,
        (lo, hi): (i64, i64),
    ) -> Result<i64, ScenarioError> {
        match x.unwrap_or(default) {
            n if (lo..=hi).contains(&n) => Ok(n),
            n => Err(self.invalid(key, format!("must be {lo}..{hi}, got {n}"))),
        }
    }
}

pub(super) fn bridge_settings(b: BridgeDoc, path: &Path) -> Result<BridgeSettings, ScenarioError> {
    let keys = Keys { path };
    let links = link_configs(&b, path)?;
    let replan = replan_config(&b, &keys)?;
    let default_id = i64::from(DEFAULT_BRIDGE_SYSTEM_ID);
    let system_id = keys.within("system_id", b.system_id, default_id, (1, 255))? as u8;
    let on_finish = match b.on_finish.as_deref().unwrap_or(DEFAULT_ON_FINISH) {
        "rtl" => OnFinish::Rtl,
        "loiter" => OnFinish::Loiter,
        "land" => OnFinish::Land,
        other => {
            return Err(keys.invalid(
                "on_finish",
                format!("must be rtl, loiter or land, got \"{other}\""),
            ))
        }
    };
    let retries = keys.within("retries", b.retries, DEFAULT_RETRIES.into(), (0, 100))? as u32;
    let withhold_until = match b
        .withhold_until
        .as_deref()
        .unwrap_or(DEFAULT_WITHHOLD_UNTIL)
    {
        "flown_past" => WithholdUntil::FlownPast,
        "heard" => WithholdUntil::Heard,
        other => {
            return Err(keys.invalid(
                "withhold_until",
                format!("must be flown_past or heard, got \"{other}\""),
            ))
        }
    };
    Ok(BridgeSettings {
        links,
        system_id,
        heartbeat_timeout_s: keys.positive(
            "heartbeat_timeout_s",
            b.heartbeat_timeout_s,
            DEFAULT_HEARTBEAT_TIMEOUT_S,
        )?,
        unheard_flight_s: keys.non_negative(
            "unheard_flight_s",
            b.unheard_flight_s,
            DEFAULT_UNHEARD_FLIGHT_S,
        )?,
        withhold_s: keys.non_negative("withhold_s", b.withhold_s, DEFAULT_WITHHOLD_S)?,
        withhold_until,
        replan_settle_s: keys.non_negative(
            "replan_settle_s",
            b.replan_settle_s,
            DEFAULT_REPLAN_SETTLE_S,
        )?,
        startup_plan_s: b
            .startup_plan_s
            .map(|x| keys.positive("startup_plan_s", Some(x), x))
            .transpose()?,
        startup_timeout_s: keys.positive(
            "startup_timeout_s",
            b.startup_timeout_s,
            DEFAULT_STARTUP_TIMEOUT_S,
        )?,
        altitude_m: keys.positive("altitude_m", b.altitude_m, DEFAULT_ALTITUDE_M)?,
        on_finish,
        start: b.start.unwrap_or(DEFAULT_START),
        upload_fence: b.upload_fence.unwrap_or(DEFAULT_UPLOAD_FENCE),
        step_timeout_s: keys.positive(
            "step_timeout_s",
            b.step_timeout_s,
            DEFAULT_STEP_TIMEOUT_S,
        )?,
        retries,
        target_type: b.target_type,
        accept_unknown: b.accept_unknown,
        operators: operators(b.operators.unwrap_or_default())
            .map_err(|reason| keys.invalid("operators", reason))?,
        operator_may_clear: b.operator_may_clear.unwrap_or(DEFAULT_OPERATOR_MAY_CLEAR),
        link_stats_s: keys.positive("link_stats_s", b.link_stats_s, DEFAULT_LINK_STATS_S)?,
        max_fence_vertices: keys.within(
            "max_fence_vertices",
            b.max_fence_vertices,
            DEFAULT_MAX_FENCE_VERTICES,
            (3, u16::MAX.into()),
        )? as usize,
        attempts: keys.within("attempts", b.attempts, DEFAULT_ATTEMPTS.into(), (1, 1000))? as u32,
        backoff_s: keys.positive("backoff_s", b.backoff_s, DEFAULT_BACKOFF_S)?,
        arm_timeout_s: keys.positive("arm_timeout_s", b.arm_timeout_s, DEFAULT_ARM_TIMEOUT_S)?,
        arm_retry_s: keys.positive("arm_retry_s", b.arm_retry_s, DEFAULT_ARM_RETRY_S)?,
        replan,
        tlog: b.tlog.map(|f| config_files::relative_to(path, &f)),
        state: b.state.map(|f| config_files::relative_to(path, &f)),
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

/// `[bridge] replan`, `replan_budget_s`, `replan_min_gain`, `replan_subteam`,
/// `replan_subteam_share`.
fn replan_config(b: &BridgeDoc, keys: &Keys<'_>) -> Result<ReplanConfig, ScenarioError> {
    let invalid = |key: &str, reason: String| keys.invalid(key, reason);
    let defaults = ReplanConfig::default();
    let policy = match b.replan.as_deref().unwrap_or(DEFAULT_REPLAN) {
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
        budget_s: keys.positive("replan_budget_s", b.replan_budget_s, defaults.budget_s)?,
        min_gain,
        subteam_size,
        subteam_share,
    })
}
