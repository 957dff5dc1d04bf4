//! `--web`: rerun's web viewer (HTML, JS and wasm built into this binary) served over
//! HTTP next to the dashboard's gRPC stream, and the page address that opens straight
//! onto that stream. The page is static files; everything it shows comes from the
//! stream, and nothing it sends reaches a node.

use anyhow::{Context, Result};
use std::net::SocketAddr;

/// The extra browser origins the stream admits for a page served at `web`. Pages
/// from localhost (an SSH tunnel's end) are admitted by rerun already; a page served
/// on another address is opened under whatever name the browser used for this
/// machine, so any host on the page's port.
pub fn origins(web: SocketAddr) -> Vec<String> {
    if web.ip().is_loopback() {
        Vec::new()
    } else {
        vec![format!("http://*:{}", web.port())]
    }
}

/// The page that opens the viewer on the stream served at `stream`.
pub fn page_url(web: SocketAddr, stream: SocketAddr) -> String {
    let stream_url = convey_viz::RerunTarget::viewer_url(reachable(stream));
    let query =
        percent_encoding::utf8_percent_encode(&stream_url, percent_encoding::NON_ALPHANUMERIC);
    format!("http://{}/?url={query}", reachable(web))
}

/// An address a browser on this machine can open (`0.0.0.0` is where a server
/// listens, not where a browser connects).
fn reachable(addr: SocketAddr) -> SocketAddr {
    if addr.ip().is_unspecified() {
        SocketAddr::new(std::net::Ipv4Addr::LOCALHOST.into(), addr.port())
    } else {
        addr
    }
}

/// Serves the web viewer at `web` for the stream served at `stream` until the
/// process ends; returns the page's address.
pub fn start(web: SocketAddr, stream: SocketAddr) -> Result<String> {
    if !web.ip().is_loopback() && stream.ip().is_loopback() {
        tracing::warn!(
            "--web {web} is reachable from other machines but the stream is served on {stream} (this machine only): remote browsers load the page but not the dashboard; serve the stream on a reachable address too (--rerun serve:0.0.0.0:{}) or tunnel both ports",
            stream.port()
        );
    }
    let page = page_url(web, stream);
    rerun::serve_web_viewer(rerun::web_viewer::WebViewerConfig {
        bind_ip: web.ip().to_string(),
        web_port: web.port().into(),
        connect_to: vec![convey_viz::RerunTarget::viewer_url(reachable(stream))],
        open_browser: false,
        ..Default::default()
    })
    .with_context(|| format!("serving the web viewer at {web}"))?
    .detach();
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_opens_the_served_stream() {
        let page = page_url(
            "127.0.0.1:9090".parse().unwrap(),
            "127.0.0.1:9877".parse().unwrap(),
        );
        assert_eq!(
            page,
            "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127%2E0%2E0%2E1%3A9877%2Fproxy"
        );
        // A wildcard bind is opened through this machine's loopback.
        let page = page_url(
            "0.0.0.0:9090".parse().unwrap(),
            "0.0.0.0:9000".parse().unwrap(),
        );
        assert!(page.starts_with("http://127.0.0.1:9090/?url="), "{page}");
        assert!(page.ends_with("127%2E0%2E0%2E1%3A9000%2Fproxy"), "{page}");
    }

    #[test]
    fn only_pages_served_elsewhere_need_an_extra_origin() {
        assert!(origins("127.0.0.1:9090".parse().unwrap()).is_empty());
        assert_eq!(
            origins("0.0.0.0:8080".parse().unwrap()),
            vec!["http://*:8080".to_string()]
        );
    }
}
