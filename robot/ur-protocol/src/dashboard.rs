//! A minimal dashboard-server client (port 29999, one text line per command), used
//! at connect to say which controller this is and whether it will accept programs
//! sent over the network (e-Series controllers refuse them in local control).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// A connection to the dashboard server.
pub struct Dashboard {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
}

impl Dashboard {
    /// Connects and reads the greeting.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> std::io::Result<Dashboard> {
        let stream = TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        let mut dashboard = Dashboard {
            reader: BufReader::new(stream.try_clone()?),
            writer: stream,
        };
        let greeting = dashboard.line()?;
        if !greeting.starts_with("Connected") {
            return Err(std::io::Error::other(format!(
                "unexpected dashboard greeting {greeting:?}"
            )));
        }
        Ok(dashboard)
    }

    fn line(&mut self) -> std::io::Result<String> {
        let mut line = String::new();
        (&mut self.reader).take(4096).read_line(&mut line)?;
        Ok(line.trim().to_string())
    }

    /// Sends one command and returns the reply line.
    pub fn ask(&mut self, command: &str) -> std::io::Result<String> {
        self.writer.write_all(format!("{command}\n").as_bytes())?;
        self.line()
    }
}

/// Logs the controller's software version and warns when an e-Series controller is
/// in local control. Best effort: a controller without a reachable dashboard is
/// still driven over RTDE.
pub fn report(addr: SocketAddr, timeout: Duration) {
    let result = (|| {
        let mut d = Dashboard::connect(addr, timeout)?;
        let version = d.ask("PolyscopeVersion")?;
        tracing::info!("controller software: {version}");
        if version.contains("URSoftware 5")
            && d.ask("is in remote control")?.eq_ignore_ascii_case("false")
        {
            tracing::warn!(
                "the controller is in local control and will not run the program convey sends; \
                 switch it to Remote Control on the teach pendant"
            );
        }
        Ok::<_, std::io::Error>(())
    })();
    if let Err(e) = result {
        tracing::warn!("dashboard at {addr} not available ({e}); continuing over RTDE only");
    }
}
