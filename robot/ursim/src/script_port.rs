//! The simulator's script ports (30001 primary, 30002 secondary, 30003 realtime):
//! they accept URScript programs (`def name():` or `sec name():` in column 1 up to
//! the `end` in column 1) and hand each complete one to the controller.

use super::controller::Controller;
use std::io::Read;
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};

/// Longest script accepted (ur-rtde's is about 42 kB).
const MAX_SCRIPT: usize = 1024 * 1024;

pub fn serve(listener: TcpListener, controller: Arc<Mutex<Controller>>) {
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let controller = controller.clone();
        let _ = std::thread::Builder::new()
            .name("script".into())
            .spawn(move || {
                if let Err(e) = session(stream, &controller) {
                    tracing::debug!("script client: {e}");
                }
            });
    }
}

fn session(mut stream: TcpStream, controller: &Mutex<Controller>) -> std::io::Result<()> {
    let mut text = Vec::new();
    let mut chunk = [0u8; 8192];
    loop {
        let n = stream.read(&mut chunk)?;
        if n == 0 {
            return Ok(());
        }
        text.extend_from_slice(&chunk[..n]);
        while let Some((program, used)) = complete_program(&text) {
            let Ok(mut c) = controller.lock() else {
                return Ok(());
            };
            let outcome = c.load_program(&program);
            drop(c);
            tracing::info!(
                "script port {}: {outcome}",
                stream.local_addr().map(|a| a.port()).unwrap_or(0)
            );
            text.drain(..used);
        }
        if text.len() > MAX_SCRIPT {
            tracing::warn!("script over {MAX_SCRIPT} bytes without a complete program; dropped");
            text.clear();
        }
    }
}

/// The first complete program in `text` and how many bytes it used.
fn complete_program(text: &[u8]) -> Option<(String, usize)> {
    let s = std::str::from_utf8(text).ok().or_else(|| {
        // Only the valid prefix: a multi-byte character may be split across reads.
        std::str::from_utf8(&text[..text.utf8_chunks().next()?.valid().len()]).ok()
    })?;
    let mut offset = 0;
    let mut start = None;
    for line in s.split_inclusive('\n') {
        if !line.ends_with('\n') {
            break;
        }
        let bare = line.trim_end();
        if start.is_none() && (bare.starts_with("def ") || bare.starts_with("sec ")) {
            start = Some(offset);
        } else if start.is_some() && bare == "end" {
            let begin = start?;
            let end = offset + line.len();
            return Some((s[begin..end].to_string(), end));
        }
        offset += line.len();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn programs_are_cut_at_their_column_one_end() {
        let text = b"def a():\n  if x:\n    y()\n  end\nend\ndef b():\n";
        let (p, used) = complete_program(text).unwrap();
        assert_eq!(p, "def a():\n  if x:\n    y()\n  end\nend\n");
        assert!(complete_program(&text[used..]).is_none());
        assert!(complete_program(b"def a():\nend").is_none());
    }
}
