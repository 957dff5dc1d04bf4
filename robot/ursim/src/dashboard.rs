//! The simulator's dashboard server (port 29999): the line protocol of the real
//! one for the commands clients use (versions, modes, program state, stop,
//! unlocking a protective stop), plus `simulate protective stop` and `simulate input
//! stall MS` (the RTDE connections read nothing for MS ms), which only the simulator
//! understands, so tests can trip them.

use super::controller::{Controller, RUNTIME_PLAYING, SAFETY_PROTECTIVE_STOP};
use convey_arm::ArmModel;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};

pub fn serve(listener: TcpListener, controller: Arc<Mutex<Controller>>) {
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let controller = controller.clone();
        let _ = std::thread::Builder::new()
            .name("dashboard".into())
            .spawn(move || {
                if let Err(e) = session(stream, &controller) {
                    tracing::debug!("dashboard client: {e}");
                }
            });
    }
}

fn session(stream: TcpStream, controller: &Mutex<Controller>) -> std::io::Result<()> {
    let mut writer = stream.try_clone()?;
    writer.write_all(b"Connected: Universal Robots Dashboard Server\n")?;
    let mut reader = BufReader::new(stream).take(64 * 1024);
    let mut line = String::new();
    loop {
        line.clear();
        reader.set_limit(64 * 1024);
        if reader.read_line(&mut line)? == 0 {
            return Ok(());
        }
        let command = line.trim();
        let Ok(mut c) = controller.lock() else {
            return Ok(());
        };
        let answer = answer(&mut c, command);
        drop(c);
        writer.write_all(answer.as_bytes())?;
        writer.write_all(b"\n")?;
        if command == "quit" {
            return Ok(());
        }
    }
}

fn answer(c: &mut Controller, command: &str) -> String {
    let lower = command.to_ascii_lowercase();
    match lower.as_str() {
        "polyscopeversion" => match c.arm {
            ArmModel::Ur10 => "URSoftware 3.15.7.106331 (Mar 01 2021)".into(),
            ArmModel::Ur10e => "URSoftware 5.12.2.1101534 (Jul 01 2022)".into(),
        },
        "get serial number" => "20185500001".into(),
        // Both answer "UR10": the dashboard names the model family, not the series.
        "get robot model" => "UR10".into(),
        "robotmode" => "Robotmode: RUNNING".into(),
        "safetymode" => format!("Safetymode: {}", safety_name(c)),
        "safetystatus" => format!("Safetystatus: {}", safety_name(c)),
        "programstate" => {
            if c.runtime_state() == RUNTIME_PLAYING {
                format!("PLAYING {}", c.program_name)
            } else {
                "STOPPED <unnamed>".into()
            }
        }
        "running" => format!("Program running: {}", c.runtime_state() == RUNTIME_PLAYING),
        "is in remote control" => "true".into(),
        "stop" => {
            c.stop_program();
            "Stopped".into()
        }
        "pause" => {
            c.stop_program();
            "Pausing program".into()
        }
        "play" => "Failed to execute: Play".into(),
        "power on" => "Powering on".into(),
        "brake release" => "Brake releasing".into(),
        "close popup" => "closing popup".into(),
        "close safety popup" => "closing safety popup".into(),
        "unlock protective stop" => {
            if c.unlock_protective_stop() {
                "Protective stop releasing".into()
            } else {
                "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop before unlocking".into()
            }
        }
        "simulate protective stop" => {
            c.protective_stop();
            tracing::warn!("protective stop (simulated on request)");
            "Protective stop triggered (ursim)".into()
        }
        "quit" => "Disconnected".into(),
        _ if lower.starts_with("simulate input stall ") => {
            match lower["simulate input stall ".len()..].trim().parse::<u64>() {
                Ok(ms) if ms <= 60_000 => {
                    c.input_stall_until =
                        Some(std::time::Instant::now() + std::time::Duration::from_millis(ms));
                    tracing::warn!("RTDE input stalled for {ms} ms (simulated on request)");
                    format!("RTDE input stalled for {ms} ms (ursim)")
                }
                _ => format!("could not understand: '{command}' (a stall of 0–60000 ms)"),
            }
        }
        _ => format!("could not understand: '{command}'"),
    }
}

fn safety_name(c: &Controller) -> &'static str {
    if c.safety_mode == SAFETY_PROTECTIVE_STOP {
        "PROTECTIVE_STOP"
    } else {
        "NORMAL"
    }
}
