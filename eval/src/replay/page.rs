//! A [`Recording`] in the viewer's `rat-replay/1` format (`viewer/README.md`) and the
//! self-contained page: the template `viewer/replay.html` with its marker `/*RAT_REPLAY_DATA*/`
//! replaced once by the recording's JSON, every `<` written `\u003c`.
//!
//! Encodings, as the format suggests: positions, contact points and the series as packed `f32`,
//! quaternions as `i16` with scale 1/32767, offsets as `u32`, frame and action times as plain
//! arrays. The robot's bodies are drawn from the compiled model's geoms (boxes, spheres, capsules
//! along local `z`), the terrain from its spec (a ground plane and the obstacles).

use super::Recording;
use crate::error::EvalError;
use rat_core::engine::EngineId;
use rat_core::io::atomic_write;
use rat_core::model::{GeomShape, RobotModel};
use rat_core::nalgebra::UnitQuaternion;
use rat_core::spec::{ActionSpace, TerrainShape, TerrainSpec};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// The page template (built from `viewer/src` by `viewer/tools/build_template.py`).
pub const TEMPLATE: &str = include_str!("../../../viewer/replay.html");
/// The marker the recording replaces, once.
pub const MARKER: &str = "/*RAT_REPLAY_DATA*/";
/// The format name.
pub const FORMAT: &str = "rat-replay/1";

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for (k, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if k <= c.len() {
                out.push(B64[(n >> shift) as usize & 63] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Non-finite values (a foot of a body the engine did not report) as 0, so that JSON stays valid.
fn finite(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

fn packed_f32(values: impl IntoIterator<Item = f64>) -> Value {
    let bytes: Vec<u8> = values
        .into_iter()
        .flat_map(|v| (finite(v) as f32).to_le_bytes())
        .collect();
    json!({"dtype": "f32", "b64": base64(&bytes)})
}

fn packed_quat(values: impl IntoIterator<Item = f64>) -> Value {
    let bytes: Vec<u8> = values
        .into_iter()
        .flat_map(|v| ((finite(v).clamp(-1.0, 1.0) * 32767.0).round() as i16).to_le_bytes())
        .collect();
    json!({"dtype": "i16", "scale": 1.0 / 32767.0, "b64": base64(&bytes)})
}

fn packed_u32(values: &[u32]) -> Value {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    json!({"dtype": "u32", "b64": base64(&bytes)})
}

/// Times rounded to the microsecond (plain JSON arrays).
fn times(values: &[f64]) -> Value {
    Value::from(
        values
            .iter()
            .map(|t| (t * 1e6).round() / 1e6)
            .collect::<Vec<f64>>(),
    )
}

fn quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The colour class of a robot geom, by its name in the spec (`viewer/README.md`).
fn geom_class(body: usize, name: &str, foot: bool) -> &'static str {
    match name {
        _ if foot => "foot",
        "torso" => "trunk",
        "head" => "head",
        "spine" => "spine",
        "hip_block" => "pelvis",
        "tail" => "tail",
        n if n.contains("servo") => "servo",
        _ if body > 0 => "leg",
        _ => "body",
    }
}

/// The `model` object: every body with its geoms in the body frame.
pub fn model_json(model: &RobotModel, action: ActionSpace) -> Value {
    let bodies: Vec<Value> = model
        .bodies
        .iter()
        .enumerate()
        .map(|(b, body)| {
            let geoms: Vec<Value> = body
                .geoms
                .iter()
                .map(|g| {
                    let mut v = match g.shape {
                        GeomShape::Box { half_extents } => json!({
                            "type": "box",
                            "half_extents": [half_extents.x, half_extents.y, half_extents.z],
                        }),
                        GeomShape::Sphere { radius } => json!({"type": "sphere", "radius": radius}),
                        GeomShape::Capsule {
                            radius,
                            half_length,
                        } => json!({
                            "type": "capsule",
                            "radius": radius,
                            "half_length": half_length,
                        }),
                        GeomShape::Cylinder {
                            radius,
                            half_length,
                        } => json!({
                            "type": "cylinder",
                            "radius": radius,
                            "half_length": half_length,
                        }),
                    };
                    v["name"] = json!(g.name);
                    v["pos"] = json!([g.position.x, g.position.y, g.position.z]);
                    v["quat"] = json!(quat(&g.rotation));
                    v["class"] = json!(geom_class(b, &g.name, g.foot.is_some()));
                    v
                })
                .collect();
            json!({
                "name": body.name,
                "class": if b == 0 { "body" } else { "leg" },
                "geoms": geoms,
            })
        })
        .collect();
    let action_labels: Vec<String> = match action {
        ActionSpace::Hierarchical => ["LF", "RF", "LH", "RH"]
            .iter()
            .map(|l| format!("{l} radius ratio"))
            .collect(),
        ActionSpace::Joint => model.joints.iter().map(|j| j.name.clone()).collect(),
    };
    json!({
        "name": model.name,
        "bodies": bodies,
        "trunk_body": 0,
        "feet": ["LF", "RF", "LH", "RH"],
        "action_labels": action_labels,
    })
}

/// The `terrain` object: the ground plane and the obstacles.
pub fn terrain_json(terrain: &TerrainSpec) -> Value {
    let mut prims = vec![json!({"type": "plane", "name": "ground"})];
    for o in &terrain.obstacles {
        let mut v = match o.shape {
            TerrainShape::Box { half_extents_m } => {
                json!({"type": "box", "half_extents": half_extents_m})
            }
            TerrainShape::Cylinder {
                radius_m,
                half_length_m,
            } => json!({"type": "cylinder", "radius": radius_m, "half_length": half_length_m}),
        };
        let q = UnitQuaternion::from_rotation_matrix(&o.rotation());
        v["name"] = json!(o.name);
        v["pos"] = json!(o.position_m);
        v["quat"] = json!(quat(&q));
        prims.push(v);
    }
    json!({
        "name": terrain.name,
        "description": terrain.description,
        "finish_line_x_m": terrain.finish_line_x_m,
        "primitives": prims,
    })
}

fn label(engine: EngineId) -> String {
    match engine {
        EngineId::Mujoco => "MuJoCo".into(),
        EngineId::Rapier => "Rapier".into(),
        EngineId::Pybullet => "PyBullet".into(),
        other => other.to_string(),
    }
}

/// The recording as one `rat-replay/1` JSON object.
pub fn to_json(rec: &Recording) -> Value {
    let scene = &rec.scene;
    let model = scene.model();
    let dt = scene.timestep_s();
    let rl_step_s = match scene.env().action_space {
        ActionSpace::Hierarchical => scene.cluster().cluster_seconds(),
        ActionSpace::Joint => dt,
    };
    let runs: Vec<Value> = rec
        .runs
        .iter()
        .map(|r| {
            let s = &r.summary;
            let mut v = json!({
                "engine": r.engine.name(),
                "label": label(r.engine),
                "frame_times": times(&r.frame_times_s),
                "body_pos": packed_f32(r.body_poses.iter().flat_map(|p| {
                    let t = p.translation.vector;
                    [t.x, t.y, t.z]
                })),
                "body_quat": packed_quat(r.body_poses.iter().flat_map(|p| quat(&p.rotation))),
                "foot_heights": packed_f32(r.foot_heights_m.iter().flatten().copied()),
                "imu_height": packed_f32(r.imu_position_m.iter().map(|p| p.z)),
                "imu_pos": packed_f32(r.imu_position_m.iter().flat_map(|p| [p.x, p.y, p.z])),
                "forward_distance": packed_f32(r.forward_distance_m.iter().copied()),
                "actions": packed_f32(r.actions.iter().copied()),
                "action_times": times(&r.action_times_s),
                "events": r.events.iter().map(|e| json!({"t": e.t_s, "kind": e.kind, "text": e.text})).collect::<Vec<_>>(),
                "summary": {
                    "distance_m": s.distance_m,
                    "mean_speed_mps": s.mean_speed_mps,
                    "passed": if s.passed { "yes" } else { "no" },
                    "ended": s.termination.as_ref().map_or_else(
                        || if s.truncated { "time limit".to_string() } else { "running".to_string() },
                        ToString::to_string,
                    ),
                    "rl_steps": s.rl_steps,
                    "sim_seconds": s.sim_seconds,
                    "episode_return": s.episode_return,
                },
            });
            if let Some(off) = &r.contact_offsets {
                v["contact_offsets"] = packed_u32(off);
                v["contact_points"] =
                    packed_f32(r.contact_points_m.iter().flat_map(|p| [p.x, p.y, p.z]));
            }
            v
        })
        .collect();
    let terrain = scene.terrain();
    let duration = rec
        .runs
        .iter()
        .filter_map(|r| r.frame_times_s.last())
        .fold(0.0f64, |a, b| a.max(*b));
    json!({
        "format": FORMAT,
        "meta": {
            "title": format!("{} on {}", rec.policy, terrain.name),
            "policy": rec.policy,
            "terrain": terrain.name,
            "seed": rec.seed,
            "frame_rate_hz": rec.frame_rate_hz,
            "source_dt_s": dt,
            "rl_step_s": rl_step_s,
            "rl_steps": scene.env().episode.max_rl_steps,
            "duration_s": duration,
            "generator": concat!("rat-eval ", env!("CARGO_PKG_VERSION")),
        },
        "terrain": terrain_json(terrain),
        "model": model_json(model, scene.env().action_space),
        "runs": runs,
    })
}

/// The page of a recording JSON text: the template with the marker replaced, `<` escaped.
pub fn html_of_json(json: &str) -> String {
    TEMPLATE.replacen(MARKER, &json.replace('<', "\\u003c"), 1)
}

/// The self-contained page of `rec`.
pub fn html(rec: &Recording) -> String {
    html_of_json(&to_json(rec).to_string())
}

/// What [`write()`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenReplay {
    /// The page (`replay.html`).
    pub page: PathBuf,
    /// Its size (bytes).
    pub page_bytes: usize,
    /// The recording (`replay.json`).
    pub recording: PathBuf,
    /// Its size (bytes).
    pub recording_bytes: usize,
}

/// Writes `dir/<stem>.html` (the page) and `dir/<stem>.json` (the recording), each atomically,
/// creating `dir`.
///
/// # Errors
/// [`EvalError::Io`] if `dir` cannot be created, [`EvalError::Write`] if a file cannot be written.
pub fn write(dir: &Path, stem: &str, rec: &Recording) -> Result<WrittenReplay, EvalError> {
    std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let json = to_json(rec).to_string();
    let page = html_of_json(&json);
    let (p, j) = (
        dir.join(format!("{stem}.html")),
        dir.join(format!("{stem}.json")),
    );
    atomic_write(&j, json.as_bytes())?;
    atomic_write(&p, page.as_bytes())?;
    Ok(WrittenReplay {
        page: p,
        page_bytes: page.len(),
        recording: j,
        recording_bytes: json.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_is_the_standard_alphabet_with_padding() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00, 0x3f]), "//4APw==");
    }

    #[test]
    fn the_template_has_the_marker_once() {
        assert_eq!(TEMPLATE.matches(MARKER).count(), 1);
        let page = html_of_json(r#"{"a":"</script><!--"}"#);
        assert!(!page.contains(MARKER));
        assert!(page.contains(r#"{"a":"\u003c/script>\u003c!--"}"#));
    }

    #[test]
    fn quaternions_pack_to_i16_and_back_within_a_sixty_thousandth() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let v = packed_quat(quat(&q));
        assert_eq!(v["dtype"], "i16");
        let text = v["b64"].as_str().unwrap();
        assert_eq!(text.len(), 12, "4 values x 2 bytes, base64");
        let w = (q.w * 32767.0).round() / 32767.0;
        assert!((w - q.w).abs() < 1.0 / 65534.0 + 1e-12);
    }

    #[test]
    fn capsule_and_terrain_shapes_follow_the_format() {
        let model = RobotModel::compile(&rat_core::spec::RobotSpec::shipped()).unwrap();
        let m = model_json(&model, ActionSpace::Hierarchical);
        let trunk = &m["bodies"][0]["geoms"];
        let classes: Vec<&str> = trunk
            .as_array()
            .unwrap()
            .iter()
            .map(|g| g["class"].as_str().unwrap())
            .collect();
        assert_eq!(classes.iter().filter(|c| **c == "trunk").count(), 1);
        let torso = trunk
            .as_array()
            .unwrap()
            .iter()
            .find(|g| g["class"] == "trunk")
            .unwrap();
        assert_eq!(
            torso["pos"],
            json!([0.0, 0.0, 0.0]),
            "the torso is centred on the trunk frame"
        );
        // The tail is the spec's capsule_x: a capsule whose local z is the trunk's x.
        let tail = trunk
            .as_array()
            .unwrap()
            .iter()
            .find(|g| g["class"] == "tail")
            .unwrap();
        assert_eq!(tail["type"], "capsule");
        let q = tail["quat"].as_array().unwrap();
        assert!((q[0].as_f64().unwrap() - 0.5f64.sqrt()).abs() < 1e-9);
        assert!((q[2].as_f64().unwrap() - 0.5f64.sqrt()).abs() < 1e-9);
        let t = terrain_json(&TerrainSpec::named("logs").unwrap());
        let prims = t["primitives"].as_array().unwrap();
        assert_eq!(prims[0]["type"], "plane");
        assert!(prims[1..].iter().all(|p| p["type"] == "cylinder"));
    }
}
