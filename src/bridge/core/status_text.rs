//! One vehicle's STATUSTEXT: texts longer than 50 bytes come in chunks of one `id` (MAVLink 2;
//! the chunk that is not full ends the text), and a text is logged once per change. Pure: fed
//! the raw text bytes, it returns whole texts and says whether one is new.
//!
//! Owns the chunks being reassembled and the last text logged. May not touch the pipeline or
//! the events: the core hands a whole text to both.

/// The longest STATUSTEXT kept: 256 chunks of 50 bytes (chunk_seq is one byte).
const STATUS_TEXT_MAX: usize = 256 * 50;

/// A vehicle's STATUSTEXT reassembly and the last text it logged.
#[derive(Debug, Default)]
pub(super) struct StatusText {
    /// A text longer than one message, being reassembled: (id, text so far).
    chunks: Option<(u16, String)>,
    /// The last text logged (a repeat of it is not logged again).
    logged: Option<String>,
}

impl StatusText {
    /// A STATUSTEXT's `text` bytes (NUL-padded) with its `id`: the whole text, trimmed, once it
    /// is complete. A text that never ends is cut at [`STATUS_TEXT_MAX`], so memory stays
    /// bounded.
    pub(super) fn receive(&mut self, id: u16, bytes: &[u8]) -> Option<String> {
        let end = bytes.iter().position(|&b| b == 0);
        let part = String::from_utf8_lossy(&bytes[..end.unwrap_or(bytes.len())]).to_string();
        let text = if id == 0 {
            part
        } else {
            let mut text = match self.chunks.take() {
                Some((so_far_id, so_far)) if so_far_id == id => so_far,
                _ => String::new(),
            };
            text.push_str(&part);
            if end.is_none() && text.len() < STATUS_TEXT_MAX {
                self.chunks = Some((id, text));
                return None;
            }
            text.truncate(STATUS_TEXT_MAX);
            text
        };
        Some(text.trim().to_string())
    }

    /// `text` differs from the last one logged (and is the last one logged from now on).
    pub(super) fn changed(&mut self, text: &str) -> bool {
        if self.logged.as_deref() == Some(text) {
            return false;
        }
        self.logged = Some(text.to_owned());
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(s: &str) -> Vec<u8> {
        let mut b = s.as_bytes().to_vec();
        if b.len() < 50 {
            b.resize(50, 0);
        }
        b
    }

    #[test]
    fn chunks_of_one_id_make_one_text_and_a_repeat_is_not_new() {
        let mut st = StatusText::default();
        let first = "a".repeat(50);
        assert_eq!(st.receive(7, &chunk(&first)), None);
        let whole = st
            .receive(7, &chunk("b end"))
            .expect("the short chunk ends it");
        assert_eq!(whole, format!("{first}b end"));
        assert!(st.changed(&whole));
        assert!(!st.changed(&whole), "logged once per change");
        assert_eq!(
            st.receive(0, &chunk("  PreArm: GPS  ")).as_deref(),
            Some("PreArm: GPS")
        );
    }

    #[test]
    fn a_new_id_drops_the_unfinished_text_and_an_endless_one_is_cut() {
        let mut st = StatusText::default();
        assert_eq!(st.receive(1, &chunk(&"x".repeat(50))), None);
        assert_eq!(st.receive(2, &chunk("y")).as_deref(), Some("y"));
        let full = "z".repeat(50);
        let mut last = None;
        for _ in 0..300 {
            last = st.receive(3, full.as_bytes());
            if last.is_some() {
                break;
            }
        }
        assert_eq!(last.map(|t| t.len()), Some(STATUS_TEXT_MAX));
    }
}
