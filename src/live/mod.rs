//! The live map (`mavfleet bridge --http ADDR`, `mavfleet demo --http ADDR`): one
//! self-contained page (embedded in the binary, no internet) that draws zones, targets and
//! vehicles and follows them over Server-Sent Events, plus `GET /api/state` (the bridge's
//! picture as JSON), `GET /api/events` (every event so far, JSON) and `GET /api/stream` (the
//! SSE stream: first the events so far, then `state` and `log` events as they happen).
//!
//! The bridge never waits for this server: its loop publishes a picture on a `watch` channel
//! (only the newest is kept) and each event on a `broadcast` channel (a client that falls
//! behind skips ahead). Built on axum (hyper and tower underneath, the tokio project's HTTP
//! stack; see ARCHITECTURE.md). JSON comes from `io::live_json` and `io::events`.
//!
//! Owns the HTTP routes and the page. May not touch the bridge's state or hold up its loop: it
//! reads only the pictures and events the runner publishes, and the JSON it serves is written
//! by `io`.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use axum::extract::State;
use axum::http::header;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{Html, IntoResponse};
use axum::routing::get;
use axum::Router;
use futures_util::stream::{self, Stream};
use tokio::sync::{broadcast, watch};

use crate::bridge::core::FleetView;
use crate::bridge::events::Event;
use crate::io::{events, live_json};

/// The page: HTML, CSS and script in one file.
const PAGE: &str = include_str!("page.html");

/// Events a slow client may fall behind by before it skips ahead.
const EVENT_BUFFER: usize = 1024;

/// The server's side of the feed: the newest picture and every event so far.
#[derive(Clone)]
pub struct Live {
    view: watch::Receiver<FleetView>,
    history: Arc<Mutex<Vec<String>>>,
    events: broadcast::Sender<String>,
}

/// Where the bridge's caller hands events to the live map (cheap to clone).
#[derive(Clone, Debug)]
pub struct EventSink {
    history: Arc<Mutex<Vec<String>>>,
    events: broadcast::Sender<String>,
}

impl EventSink {
    pub fn push(&self, e: &Event) {
        let line = events::to_json_line(e);
        // History and broadcast change together, so a new client sees each event once.
        if let Ok(mut h) = self.history.lock() {
            h.push(line.clone());
            let _ = self.events.send(line);
        }
    }
}

impl Live {
    /// A feed and the sender the bridge publishes its picture on (`bridge::run::Taps::view`).
    pub fn new() -> (Self, watch::Sender<FleetView>) {
        let (tx, view) = watch::channel(FleetView::waiting());
        let (events, _) = broadcast::channel(EVENT_BUFFER);
        let live = Self {
            view,
            history: Arc::default(),
            events,
        };
        (live, tx)
    }

    pub fn sink(&self) -> EventSink {
        EventSink {
            history: self.history.clone(),
            events: self.events.clone(),
        }
    }

    /// Binds `addr` and serves until the process ends; returns the bound address (port 0
    /// picks a free one).
    pub async fn serve(self, addr: SocketAddr) -> std::io::Result<SocketAddr> {
        let listener = tokio::net::TcpListener::bind(addr).await?;
        let bound = listener.local_addr()?;
        let app = Router::new()
            .route("/", get(page))
            .route("/api/state", get(state))
            .route("/api/events", get(event_list))
            .route("/api/stream", get(stream_events))
            .with_state(self);
        tokio::spawn(async move {
            // The server only ends with the process; an accept error ends the map, not the fleet.
            let _ = axum::serve(listener, app).await;
        });
        Ok(bound)
    }
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

fn json_response(body: String) -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], body)
}

async fn state(State(live): State<Live>) -> impl IntoResponse {
    let body = live_json::view_json(&live.view.borrow());
    json_response(body)
}

async fn event_list(State(live): State<Live>) -> impl IntoResponse {
    let lines = live.history.lock().map(|h| h.clone()).unwrap_or_default();
    json_response(format!("[{}]", lines.join(",")))
}

/// What one SSE client still has to be sent.
struct Client {
    backlog: std::collections::VecDeque<String>,
    view: watch::Receiver<FleetView>,
    events: broadcast::Receiver<String>,
    first_state: bool,
    /// False once the bridge has stopped publishing (its last picture stays on the page).
    view_open: bool,
}

async fn stream_events(
    State(live): State<Live>,
) -> Sse<impl Stream<Item = Result<SseEvent, Infallible>>> {
    // Subscribed under the history lock: nothing is missed or sent twice.
    let (backlog, events) = match live.history.lock() {
        Ok(h) => (h.iter().cloned().collect(), live.events.subscribe()),
        Err(_) => (Default::default(), live.events.subscribe()),
    };
    let client = Client {
        backlog,
        view: live.view.clone(),
        events,
        first_state: true,
        view_open: true,
    };
    let s = stream::unfold(client, |mut c| async move {
        let ev = next_sse(&mut c).await?;
        Some((Ok(ev), c))
    });
    Sse::new(s).keep_alive(KeepAlive::default())
}

async fn next_sse(c: &mut Client) -> Option<SseEvent> {
    if let Some(line) = c.backlog.pop_front() {
        return Some(SseEvent::default().event("log").data(line));
    }
    if c.first_state {
        c.first_state = false;
        let body = live_json::view_json(&c.view.borrow_and_update());
        return Some(SseEvent::default().event("state").data(body));
    }
    loop {
        tokio::select! {
            changed = c.view.changed(), if c.view_open => {
                if changed.is_err() {
                    c.view_open = false;
                    continue;
                }
                let body = live_json::view_json(&c.view.borrow_and_update());
                return Some(SseEvent::default().event("state").data(body));
            }
            line = c.events.recv() => match line {
                Ok(line) => return Some(SseEvent::default().event("log").data(line)),
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                // The live server holds a sender: the channel closes only with it.
                Err(broadcast::error::RecvError::Closed) => return None,
            },
        }
    }
}
