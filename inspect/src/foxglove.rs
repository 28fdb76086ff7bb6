//! Foxglove well-known message types used by the scene (`foxglove.SceneUpdate`
//! and what it nests), as serde types whose JSON matches the official JSON
//! Schema in `schemas/foxglove/SceneUpdate.json` (copied unchanged from
//! foxglove-sdk, MIT; see the LICENSE there). Foxglove recognises the
//! channel when the schema record's name is the schema's title and its
//! encoding is `jsonschema`. Nothing here knows about recordings.

use nalgebra as na;
use serde::Serialize;
use serde_json::Value;

/// The official JSON Schema of `foxglove.SceneUpdate`, byte for byte.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../../schemas/foxglove/SceneUpdate.json");
/// Schema record name (= the schema's `title`).
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// MCAP schema encoding of the schema record.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// MCAP message encoding of the channel.
pub const MESSAGE_ENCODING: &str = "json";

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Duration {
    pub sec: i64,
    pub nsec: u32,
}

impl Duration {
    /// Zero lifetime: the entity stays until replaced or deleted.
    pub const FOREVER: Duration = Duration { sec: 0, nsec: 0 };
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vector3 {
    pub fn new([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }

    pub fn uniform(v: f64) -> Self {
        Self { x: v, y: v, z: v }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// The shortest rotation taking unit vector `from` onto direction `to`
    /// (`to` need not be normalised; zero gives the identity).
    pub fn rotation_between(from: [f64; 3], to: [f64; 3]) -> Self {
        let (from, to) = (na::Vector3::from(from), na::Vector3::from(to));
        let n = to.norm();
        if n == 0.0 || !n.is_finite() {
            return Self::IDENTITY;
        }
        let d = to / n;
        let dot = from.dot(&d);
        if dot < -1.0 + 1e-12 {
            // Opposite: half a turn about any axis perpendicular to `from`.
            let axis = if from.x.abs() < 0.9 {
                from.cross(&na::Vector3::x())
            } else {
                from.cross(&na::Vector3::y())
            };
            let axis = axis / axis.norm();
            return Self {
                x: axis.x,
                y: axis.y,
                z: axis.z,
                w: 0.0,
            };
        }
        let c = from.cross(&d);
        let w = 1.0 + dot;
        // |(c, w)| summed in component order: nalgebra's own norm of a
        // 4-vector adds the components pairwise.
        let m = (c.norm_squared() + w * w).sqrt();
        Self {
            x: c.x / m,
            y: c.y / m,
            z: c.z / m,
            w: w / m,
        }
    }

    /// Rotates `v` by this (unit) quaternion.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let u = na::Vector3::new(self.x, self.y, self.z);
        let v = na::Vector3::from(v);
        let t = u.cross(&v) * 2.0;
        (v + t * self.w + u.cross(&t)).into()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    pub fn at(position: [f64; 3]) -> Self {
        Self {
            position: Vector3::new(position),
            orientation: Quaternion::IDENTITY,
        }
    }

    /// At `position`, with the local z axis along `direction` (cylinders).
    pub fn z_along(position: [f64; 3], direction: [f64; 3]) -> Self {
        Self {
            position: Vector3::new(position),
            orientation: Quaternion::rotation_between([0.0, 0.0, 1.0], direction),
        }
    }

    /// At `position`, with the local x axis along `direction` (arrows).
    pub fn x_along(position: [f64; 3], direction: [f64; 3]) -> Self {
        Self {
            position: Vector3::new(position),
            orientation: Quaternion::rotation_between([1.0, 0.0, 0.0], direction),
        }
    }
}

/// RGBA, each in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }

    /// Linear blend from `self` (t = 0) to `other` (t = 1), clamped.
    pub fn blend(self, other: Color, t: f64) -> Color {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
        let m = |a: f64, b: f64| a + (b - a) * t;
        Color::rgba(
            m(self.r, other.r),
            m(self.g, other.g),
            m(self.b, other.b),
            m(self.a, other.a),
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpherePrimitive {
    pub pose: Pose,
    /// Diameters along x, y, z.
    pub size: Vector3,
    pub color: Color,
}

/// A cylinder (or cone) whose flat faces are perpendicular to its local z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    /// Bounding box: diameters along x and y, height along z.
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

impl CylinderPrimitive {
    /// A straight cylinder centred at `centre` along `direction`.
    pub fn new(
        centre: [f64; 3],
        direction: [f64; 3],
        diameter: f64,
        height: f64,
        color: Color,
    ) -> Self {
        Self {
            pose: Pose::z_along(centre, direction),
            size: Vector3 {
                x: diameter,
                y: diameter,
                z: height,
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        }
    }
}

/// An arrow along its local +x, starting at its pose position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// One entity of a scene; primitive kinds this crate does not use stay
/// empty lists (the schema requires every list).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<Value>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<Value>,
    pub triangles: Vec<Value>,
    pub texts: Vec<Value>,
    pub models: Vec<Value>,
}

impl SceneEntity {
    /// An empty entity `id` in `frame_id` at `timestamp` that stays until
    /// an entity with the same id replaces it.
    pub fn new(id: &str, frame_id: &str, timestamp: Time) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Duration::FOREVER,
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }

    pub fn with_metadata(mut self, key: &str, value: impl ToString) -> Self {
        self.metadata.push(KeyValuePair {
            key: key.into(),
            value: value.to_string(),
        });
        self
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Unused here: every update replaces its entities by id.
    pub deletions: Vec<Value>,
    pub entities: Vec<SceneEntity>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12)
    }

    #[test]
    fn rotation_between_takes_the_axis_onto_the_direction() {
        let z = [0.0, 0.0, 1.0];
        for d in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, -2.0, 0.5],
        ] {
            let n = na::Vector3::from(d).norm();
            let unit = d.map(|c| c / n);
            let q = Quaternion::rotation_between(z, d);
            assert!(close(q.rotate(z), unit), "{d:?}: {:?}", q.rotate(z));
            let q = Quaternion::rotation_between([1.0, 0.0, 0.0], d);
            assert!(close(q.rotate([1.0, 0.0, 0.0]), unit), "{d:?}");
        }
        let q = Quaternion::rotation_between([1.0, 0.0, 0.0], [-3.0, 0.0, 0.0]);
        assert!(close(q.rotate([1.0, 0.0, 0.0]), [-1.0, 0.0, 0.0]));
    }
}
