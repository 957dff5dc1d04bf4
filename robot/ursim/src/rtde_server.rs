//! The simulator's RTDE server (port 30004): protocol version negotiation,
//! controller version, output/input recipes with the real variable names and types,
//! start/pause, data packages at the recipe frequency, and inputs written into the
//! controller's registers.

use super::controller::Controller;
use convey_node::Pacer;
use convey_ur_protocol::protocol::{
    self, DATA_PACKAGE, DataType, GET_URCONTROL_VERSION, PAUSE, ProtocolError,
    REQUEST_PROTOCOL_VERSION, Reader, SETUP_INPUTS, SETUP_OUTPUTS, START, Value,
};
use convey_ur_protocol::variables;
use std::collections::HashMap;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The kernel's receive buffer of an RTDE connection: fixed (Linux would grow it to
/// megabytes), so that a simulated input stall fills it within about a second.
const RECEIVE_BUFFER: usize = 16 * 1024;

/// Which connection owns which input variable (a second writer gets `IN_USE`).
pub type InputOwners = Mutex<HashMap<String, u64>>;

pub fn serve(listener: TcpListener, controller: Arc<Mutex<Controller>>, owners: Arc<InputOwners>) {
    static NEXT_ID: AtomicU64 = AtomicU64::new(1);
    // Set on the listener, so that each connection starts with it (and its window is
    // negotiated for it).
    if let Err(e) = socket2::SockRef::from(&listener).set_recv_buffer_size(RECEIVE_BUFFER) {
        tracing::warn!("RTDE connections keep the kernel's receive buffer: {e}");
    }
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        let controller = controller.clone();
        let owners = owners.clone();
        let peer = stream
            .peer_addr()
            .map(|a| a.to_string())
            .unwrap_or_default();
        let spawned = std::thread::Builder::new()
            .name(format!("rtde-{id}"))
            .spawn(move || {
                tracing::info!("RTDE client {peer} connected");
                let mut connection = match Connection::new(id, stream, controller, owners.clone()) {
                    Ok(c) => c,
                    Err(e) => return tracing::warn!("RTDE client {peer}: {e}"),
                };
                let result = connection.run();
                connection.stop_streaming();
                if let Ok(mut o) = owners.lock() {
                    o.retain(|_, owner| *owner != id);
                }
                match result {
                    Err(ProtocolError::Io(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                        tracing::info!("RTDE client {peer} disconnected")
                    }
                    Err(e) => tracing::warn!("RTDE client {peer}: {e}"),
                    Ok(()) => {}
                }
            });
        if let Err(e) = spawned {
            tracing::error!("cannot serve an RTDE client: {e}");
        }
    }
}

struct OutputRecipe {
    id: u8,
    names: Vec<String>,
    frequency: f64,
}

struct InputRecipe {
    names: Vec<String>,
    types: Vec<DataType>,
}

struct Connection {
    id: u64,
    stream: TcpStream,
    writer: Arc<Mutex<TcpStream>>,
    controller: Arc<Mutex<Controller>>,
    owners: Arc<InputOwners>,
    protocol_version: u16,
    outputs: Vec<OutputRecipe>,
    inputs: Vec<InputRecipe>,
    streaming: Option<(Arc<AtomicBool>, std::thread::JoinHandle<()>)>,
}

impl Connection {
    fn new(
        id: u64,
        stream: TcpStream,
        controller: Arc<Mutex<Controller>>,
        owners: Arc<InputOwners>,
    ) -> std::io::Result<Connection> {
        stream.set_nodelay(true)?;
        let writer = Arc::new(Mutex::new(stream.try_clone()?));
        Ok(Connection {
            id,
            stream,
            writer,
            controller,
            owners,
            protocol_version: 1,
            outputs: Vec::new(),
            inputs: Vec::new(),
            streaming: None,
        })
    }

    fn reply(&self, kind: u8, payload: &[u8]) -> Result<(), ProtocolError> {
        let mut w = self
            .writer
            .lock()
            .map_err(|_| ProtocolError::Refused("writer poisoned".into()))?;
        protocol::write_package(&mut *w, kind, payload)?;
        Ok(())
    }

    /// Reads nothing while a simulated input stall lasts: the client's packages pile
    /// up in the socket, as with a controller that stopped reading it.
    fn wait_out_a_stall(&self) {
        let until = self
            .controller
            .lock()
            .ok()
            .and_then(|c| c.input_stall_until);
        if let Some(left) = until.and_then(|t| t.checked_duration_since(std::time::Instant::now()))
        {
            std::thread::sleep(left);
        }
    }

    fn run(&mut self) -> Result<(), ProtocolError> {
        let mut buf = Vec::with_capacity(1024);
        loop {
            self.wait_out_a_stall();
            let kind = protocol::read_package(&mut self.stream, &mut buf)?;
            let mut r = Reader::new(kind, &buf);
            match kind {
                REQUEST_PROTOCOL_VERSION => {
                    let v = r.u16()?;
                    let ok = v == 1 || v == 2;
                    if ok {
                        self.protocol_version = v;
                    }
                    self.reply(kind, &[ok as u8])?;
                }
                GET_URCONTROL_VERSION => {
                    let v = self
                        .controller
                        .lock()
                        .map(|c| c.version())
                        .map_err(|_| poisoned())?;
                    let mut out = Vec::new();
                    for n in [v.major, v.minor, v.bugfix, v.build] {
                        out.extend_from_slice(&n.to_be_bytes());
                    }
                    self.reply(kind, &out)?;
                }
                SETUP_OUTPUTS => {
                    let frequency = if self.protocol_version >= 2 {
                        r.f64()?
                    } else {
                        125.0
                    };
                    let names = protocol::split_names(r.rest());
                    let max = self
                        .controller
                        .lock()
                        .map(|c| c.arm.rtde_frequency())
                        .map_err(|_| poisoned())?;
                    let types: Vec<String> = names
                        .iter()
                        .map(|n| {
                            variables::output_type(n)
                                .map_or("NOT_FOUND", |t| t.name())
                                .to_string()
                        })
                        .collect();
                    let valid = !names.is_empty()
                        && types.iter().all(|t| t != "NOT_FOUND")
                        && frequency > 0.0
                        && frequency <= max;
                    let id = if valid {
                        self.outputs.len() as u8 + 1
                    } else {
                        0
                    };
                    if valid {
                        self.outputs.push(OutputRecipe {
                            id,
                            names: names.clone(),
                            frequency,
                        });
                    } else {
                        tracing::warn!(
                            "refused output recipe at {frequency} Hz: {:?}",
                            unknown(&names, &types)
                        );
                    }
                    let mut out = vec![id];
                    out.extend_from_slice(types.join(",").as_bytes());
                    self.reply(kind, &out)?;
                }
                SETUP_INPUTS => {
                    let names = protocol::split_names(r.rest());
                    let mut owners = self.owners.lock().map_err(|_| poisoned())?;
                    let types: Vec<String> = names
                        .iter()
                        .map(|n| match variables::input_type(n) {
                            None => "NOT_FOUND".to_string(),
                            Some(_) if owners.get(n).is_some_and(|o| *o != self.id) => {
                                "IN_USE".to_string()
                            }
                            Some(t) => t.name().to_string(),
                        })
                        .collect();
                    let valid = !names.is_empty()
                        && types.iter().all(|t| t != "NOT_FOUND" && t != "IN_USE");
                    let id = if valid && self.inputs.len() < 254 {
                        self.inputs.len() as u8 + 1
                    } else {
                        0
                    };
                    if id != 0 {
                        for n in &names {
                            owners.insert(n.clone(), self.id);
                        }
                        let parsed = names
                            .iter()
                            .filter_map(|n| variables::input_type(n))
                            .collect();
                        self.inputs.push(InputRecipe {
                            names: names.clone(),
                            types: parsed,
                        });
                    } else {
                        tracing::warn!("refused input recipe: {:?}", unknown(&names, &types));
                    }
                    drop(owners);
                    let mut out = vec![id];
                    out.extend_from_slice(types.join(",").as_bytes());
                    self.reply(kind, &out)?;
                }
                START => {
                    // The reply goes out before the first data package, as on a
                    // controller: ur-rtde counts a data package read in its place as
                    // a failed start.
                    let ok = !self.outputs.is_empty();
                    self.reply(kind, &[ok as u8])?;
                    if ok {
                        self.start_streaming();
                    }
                }
                PAUSE => {
                    self.stop_streaming();
                    self.reply(kind, &[1])?;
                }
                DATA_PACKAGE => self.apply_inputs(&mut r)?,
                other => tracing::debug!("ignoring RTDE package {:?}", other as char),
            }
        }
    }

    fn apply_inputs(&self, r: &mut Reader<'_>) -> Result<(), ProtocolError> {
        let id = r.u8()? as usize;
        let Some(recipe) = id.checked_sub(1).and_then(|i| self.inputs.get(i)) else {
            return Err(ProtocolError::Refused(format!(
                "data package for unknown input recipe {id}"
            )));
        };
        // Decode the whole package before applying any of it.
        let mut values = [Value::Bool(false); 64];
        let n = recipe.types.len().min(values.len());
        for (slot, t) in values.iter_mut().zip(&recipe.types) {
            *slot = Value::decode(*t, r)?;
        }
        let mut c = self.controller.lock().map_err(|_| poisoned())?;
        for (name, value) in recipe.names.iter().zip(&values[..n]) {
            c.set_input(name, *value);
        }
        Ok(())
    }

    fn start_streaming(&mut self) {
        self.stop_streaming();
        let Some(recipe) = self.outputs.last() else {
            return;
        };
        let stop = Arc::new(AtomicBool::new(false));
        let (names, id, frequency) = (recipe.names.clone(), recipe.id, recipe.frequency);
        let (controller, writer, flag) =
            (self.controller.clone(), self.writer.clone(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("rtde-out".into())
            .spawn(move || {
                let mut pacer = Pacer::new(Duration::from_secs_f64(1.0 / frequency));
                let mut payload = Vec::with_capacity(1024);
                let mut package = Vec::with_capacity(1024);
                while !flag.load(Ordering::Relaxed) {
                    payload.clear();
                    payload.push(id);
                    {
                        let Ok(c) = controller.lock() else { return };
                        for name in &names {
                            if let Some(v) = c.output(name) {
                                v.encode(&mut payload);
                            }
                        }
                    }
                    protocol::frame(DATA_PACKAGE, &payload, &mut package);
                    let Ok(mut w) = writer.lock() else { return };
                    if std::io::Write::write_all(&mut *w, &package).is_err() {
                        return;
                    }
                    drop(w);
                    pacer.wait();
                }
            });
        if let Ok(handle) = handle {
            self.streaming = Some((stop, handle));
        }
    }

    fn stop_streaming(&mut self) {
        if let Some((stop, handle)) = self.streaming.take() {
            stop.store(true, Ordering::Relaxed);
            let _ = handle.join();
        }
    }
}

fn poisoned() -> ProtocolError {
    ProtocolError::Refused("controller state poisoned".into())
}

fn unknown(names: &[String], types: &[String]) -> Vec<String> {
    names
        .iter()
        .zip(types)
        .filter(|(_, t)| *t == "NOT_FOUND" || *t == "IN_USE")
        .map(|(n, t)| format!("{n}: {t}"))
        .collect()
}
