//! Drives one sans-IO transfer engine over a link until it ends: the glue between
//! `mavlink::transfer` and the sockets, with tokio's clock.

use tokio::sync::mpsc;

use super::{LinkEvent, LinkHandle};
use crate::mavlink::transfer::{Outcome, Transfer, TransferError};
use crate::mavlink::Endpoint;

/// Runs `engine` against `target_system` over `link`, reading frames from `events` (frames
/// from other systems are passed to the engine too; it ignores them). Returns the outcome, or a
/// cancellation when the link's event stream ends.
pub async fn run_transfer<T: Transfer>(
    engine: &mut T,
    link: &LinkHandle,
    target_system: u8,
    events: &mut mpsc::UnboundedReceiver<LinkEvent>,
) -> Result<Outcome, TransferError> {
    loop {
        while let Some(m) = engine.poll_transmit() {
            link.send(Some(target_system), m);
        }
        if let Some(o) = engine.outcome() {
            return o.clone();
        }
        let deadline = engine.poll_timeout().map(tokio::time::Instant::from_std);
        tokio::select! {
            ev = events.recv() => match ev {
                Some(LinkEvent::Frame { frame, .. }) => {
                    let now = tokio::time::Instant::now().into_std();
                    engine.handle_message(Endpoint::new(frame.system, frame.component), &frame.msg, now);
                }
                // A suspect frame is not taken as the target's answer.
                Some(LinkEvent::Error { .. } | LinkEvent::Opened { .. } | LinkEvent::Suspect { .. }) => {}
                None => engine.cancel(),
            },
            _ = sleep_until_opt(deadline) => {
                engine.handle_timeout(tokio::time::Instant::now().into_std());
            }
        }
    }
}

async fn sleep_until_opt(t: Option<tokio::time::Instant>) {
    match t {
        Some(t) => tokio::time::sleep_until(t).await,
        None => std::future::pending().await,
    }
}

/// Waits until a frame from `system` arrives (a vehicle is discovered). Other frames are dropped.
pub async fn wait_for_system(
    events: &mut mpsc::UnboundedReceiver<LinkEvent>,
    system: u8,
) -> Option<crate::mavlink::codec::Frame> {
    while let Some(ev) = events.recv().await {
        if let LinkEvent::Frame { frame, .. } = ev {
            if frame.system == system {
                return Some(frame);
            }
        }
    }
    None
}
