//! A blocking RTDE client (protocol version 2): handshake, controller version,
//! output and input recipes, start, data packages.

use super::protocol::{
    self, DATA_PACKAGE, DataType, GET_URCONTROL_VERSION, ProtocolError, REQUEST_PROTOCOL_VERSION,
    Reader, SETUP_INPUTS, SETUP_OUTPUTS, START, TEXT_MESSAGE,
};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// The controller's software version (URControl).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ControllerVersion {
    /// 3 on CB3, 5 on e-Series.
    pub major: u32,
    /// Minor version.
    pub minor: u32,
    /// Bug-fix version.
    pub bugfix: u32,
    /// Build number.
    pub build: u32,
}

impl ControllerVersion {
    /// e-Series (URControl 5 and later) streams at 500 Hz, CB3 at 125 Hz.
    pub fn max_frequency(&self) -> f64 {
        if self.major >= 5 { 500.0 } else { 125.0 }
    }
}

impl std::fmt::Display for ControllerVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}.{}.{}.{}",
            self.major, self.minor, self.bugfix, self.build
        )
    }
}

/// An output or input recipe the controller accepted.
#[derive(Clone, Debug)]
pub struct Recipe {
    /// Its id in data packages.
    pub id: u8,
    /// Its variables, in order.
    pub names: Vec<String>,
    /// Each variable's type.
    pub types: Vec<DataType>,
}

impl Recipe {
    /// Where `name` is in the recipe.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// An RTDE connection to a controller (port 30004).
pub struct RtdeClient {
    stream: TcpStream,
    buf: Vec<u8>,
}

impl RtdeClient {
    /// Connects, with `timeout` for the connection and every read and write.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<RtdeClient, ProtocolError> {
        let stream = TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        Ok(RtdeClient {
            stream,
            buf: Vec::with_capacity(4096),
        })
    }

    /// The TCP stream (to shut it down from another thread).
    pub fn stream(&self) -> &TcpStream {
        &self.stream
    }

    /// Sends a request and returns the payload of the reply of the same type,
    /// logging (and skipping) text messages the controller sends in between.
    fn request(&mut self, kind: u8, payload: &[u8]) -> Result<Vec<u8>, ProtocolError> {
        protocol::write_package(&mut self.stream, kind, payload)?;
        for _ in 0..64 {
            let got = protocol::read_package(&mut self.stream, &mut self.buf)?;
            if got == kind {
                return Ok(self.buf.clone());
            }
            if got == TEXT_MESSAGE {
                tracing::info!("controller: {}", text_message(&self.buf));
            }
        }
        Err(ProtocolError::Refused(format!(
            "no reply to request {:?}",
            kind as char
        )))
    }

    /// Asks for protocol version 2; refused by controllers that do not speak it.
    pub fn negotiate_protocol_version(&mut self) -> Result<(), ProtocolError> {
        let reply = self.request(REQUEST_PROTOCOL_VERSION, &2u16.to_be_bytes())?;
        match reply.first() {
            Some(1) => Ok(()),
            _ => Err(ProtocolError::Refused(
                "the controller does not speak RTDE protocol version 2".into(),
            )),
        }
    }

    /// The controller's version.
    pub fn controller_version(&mut self) -> Result<ControllerVersion, ProtocolError> {
        let reply = self.request(GET_URCONTROL_VERSION, &[])?;
        let mut r = Reader::new(GET_URCONTROL_VERSION, &reply);
        Ok(ControllerVersion {
            major: r.u32()?,
            minor: r.u32()?,
            bugfix: r.u32()?,
            build: r.u32()?,
        })
    }

    /// Sets up an output recipe of `names` at `frequency` Hz.
    pub fn setup_outputs(
        &mut self,
        frequency: f64,
        names: &[&str],
    ) -> Result<Recipe, ProtocolError> {
        let mut payload = frequency.to_be_bytes().to_vec();
        payload.extend_from_slice(names.join(",").as_bytes());
        let reply = self.request(SETUP_OUTPUTS, &payload)?;
        recipe(&reply, names, "output")
    }

    /// Sets up an input recipe of `names`.
    pub fn setup_inputs(&mut self, names: &[&str]) -> Result<Recipe, ProtocolError> {
        let reply = self.request(SETUP_INPUTS, names.join(",").as_bytes())?;
        recipe(&reply, names, "input")
    }

    /// Starts the output stream.
    pub fn start(&mut self) -> Result<(), ProtocolError> {
        match self.request(START, &[])?.first() {
            Some(1) => Ok(()),
            _ => Err(ProtocolError::Refused(
                "the controller refused to start RTDE streaming".into(),
            )),
        }
    }

    /// Reads the next data package; returns the recipe id and its payload.
    pub fn receive(&mut self) -> Result<(u8, &[u8]), ProtocolError> {
        loop {
            let kind = protocol::read_package(&mut self.stream, &mut self.buf)?;
            match kind {
                DATA_PACKAGE if !self.buf.is_empty() => return Ok((self.buf[0], &self.buf[1..])),
                TEXT_MESSAGE => tracing::info!("controller: {}", text_message(&self.buf)),
                other => tracing::debug!("ignoring RTDE package {:?}", other as char),
            }
        }
    }
}

fn recipe(reply: &[u8], names: &[&str], side: &str) -> Result<Recipe, ProtocolError> {
    let mut r = Reader::new(b'O', reply);
    let id = r.u8()?;
    let types_text = protocol::split_names(r.rest());
    if types_text.len() != names.len() {
        return Err(ProtocolError::Refused(format!(
            "{side} recipe: asked for {} variables, got {} types",
            names.len(),
            types_text.len()
        )));
    }
    let mut types = Vec::with_capacity(names.len());
    for (name, t) in names.iter().zip(&types_text) {
        match t.as_str() {
            "NOT_FOUND" => {
                return Err(ProtocolError::Refused(format!(
                    "the controller has no {side} {name:?}"
                )));
            }
            "IN_USE" => {
                return Err(ProtocolError::Refused(format!(
                    "{side} {name:?} is in use by another RTDE client"
                )));
            }
            t => types.push(DataType::parse(t)?),
        }
    }
    if id == 0 {
        return Err(ProtocolError::Refused(format!(
            "the controller refused the {side} recipe"
        )));
    }
    Ok(Recipe {
        id,
        names: names.iter().map(|s| s.to_string()).collect(),
        types,
    })
}

/// A v2 text message: length-prefixed message and source, then a level.
fn text_message(payload: &[u8]) -> String {
    let mut r = Reader::new(TEXT_MESSAGE, payload);
    let parsed = (|| {
        let n = r.u8()? as usize;
        let rest = r.rest();
        let message = rest
            .get(..n)
            .ok_or(ProtocolError::Truncated { kind: 'M' })?;
        Ok::<_, ProtocolError>(String::from_utf8_lossy(message).into_owned())
    })();
    parsed.unwrap_or_else(|_| String::from_utf8_lossy(payload).into_owned())
}
