//! The machine as Foxglove 3-D scenes (`foxglove.SceneUpdate`): the rotor on its two auxiliary
//! bearings and their dampers, moving with the orbit, and a top-down orbit view per bearing.
//!
//! Radial motion is a few hundred micrometres on a rotor of centimetres, so the machine scene
//! draws radial displacements magnified by [`SceneGeometry::magnification`] (the bearing's
//! clearance shown as a quarter of the journal's radius) and lengths as they are. A journal of
//! radius R at displacement e sits in a bore drawn with radius R + K·c, so it touches the bore in
//! the picture exactly when |e| = c. The orbit scenes are 2-D at one scene metre per millimetre
//! of displacement ([`ORBIT_SCALE`]): the journal's trail inside its clearance circle.

use std::collections::VecDeque;

use foxglove::schemas::{
    Color, CylinderPrimitive, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, TextPrimitive, Timestamp, Vector3, line_primitive,
};

use crate::config::MachineConfig;
use crate::sim::reduced::BEARINGS;

/// Frame of the machine scene: z along the shaft from its first end, x and y as the housing's.
pub const MACHINE_FRAME: &str = "machine";
/// Frames of the orbit scenes, one per auxiliary bearing.
pub const ORBIT_FRAMES: [&str; BEARINGS] = ["orbit_a", "orbit_b"];
/// Scene metres per metre of displacement in the orbit scenes: 1 m of scene is 1 mm of orbit.
pub const ORBIT_SCALE: f64 = 1e3;
/// Points of a drawn circle.
const CIRCLE_POINTS: usize = 96;
/// The clearance as a fraction of the journal radius in the machine scene.
const CLEARANCE_SHOWN: f64 = 0.25;

/// What the scenes draw of a machine, from its configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneGeometry {
    /// Shaft sections: start and end along the shaft and outer diameter.
    shaft: Vec<(f64, f64, f64)>,
    /// Disks: centre along the shaft, width and outer diameter.
    disks: Vec<(f64, f64, f64)>,
    /// Auxiliary bearings: position along the shaft.
    bearing_z_m: [f64; BEARINGS],
    /// Journal radius at the bearings (bore radius less the clearance).
    journal_radius_m: f64,
    /// Outer-race radius and width of the bearings.
    outer_radius_m: f64,
    bearing_width_m: f64,
    /// Radial clearance of the bearings.
    clearance_m: f64,
    /// Radial clearance of the dampers, if the outer races sit in dampers.
    damper_clearance_m: Option<f64>,
    /// Radial displacements are drawn this many times larger in the machine scene.
    pub magnification: f64,
}

impl SceneGeometry {
    /// The geometry of `config`; `None` for a machine without auxiliary bearings.
    pub fn of(config: &MachineConfig) -> Option<Self> {
        let ab = config.auxiliary_bearing.as_ref()?;
        let [za, zb] = [*ab.positions_m.first()?, *ab.positions_m.get(1)?];
        let mut shaft = Vec::new();
        let mut at = 0.0;
        for s in &config.rotor.sections {
            shaft.push((at, at + s.length_m, s.outer_diameter_m));
            at += s.length_m;
        }
        let disks = config
            .rotor
            .disks
            .iter()
            .filter_map(|d| Some((d.position_m, d.width_m?, d.outer_diameter_m?)))
            .collect();
        let journal_radius_m = ab.bearing.bore_diameter_m / 2.0 - ab.radial_clearance_m;
        Some(Self {
            shaft,
            disks,
            bearing_z_m: [za, zb],
            journal_radius_m,
            outer_radius_m: ab.bearing.outer_diameter_m / 2.0,
            bearing_width_m: ab.bearing.width_m,
            clearance_m: ab.radial_clearance_m,
            damper_clearance_m: config.sfd.as_ref().map(|s| s.radial_clearance_m),
            magnification: CLEARANCE_SHOWN * journal_radius_m / ab.radial_clearance_m,
        })
    }
}

/// The state a scene shows, from a state sample or from a logged message.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SceneInput {
    /// Simulated time.
    pub time_ns: u64,
    /// Journal centre at each auxiliary bearing.
    pub journal_xy_m: [[f64; 2]; BEARINGS],
    /// Outer-race centre at each bearing.
    pub outer_xy_m: [[f64; 2]; BEARINGS],
    /// Whether each journal is in contact.
    pub contact: [bool; BEARINGS],
    /// Rotor spin angle.
    pub spin_angle_rad: f64,
    /// Rotor spin speed.
    pub spin_speed_rpm: f64,
}

/// Builds the scenes, keeping each journal's recent trail.
#[derive(Debug, Clone)]
pub struct SceneBuilder {
    geometry: SceneGeometry,
    trail: [VecDeque<(u64, [f64; 2])>; BEARINGS],
    trail_ns: u64,
}

const GREY: Color = rgba(0.62, 0.65, 0.70, 1.0);
const STEEL: Color = rgba(0.45, 0.55, 0.68, 1.0);
const RACE: Color = rgba(0.30, 0.69, 0.31, 1.0);
const CONTACT: Color = rgba(0.90, 0.16, 0.16, 1.0);
const DAMPER: Color = rgba(0.25, 0.55, 0.95, 0.8);
const TRAIL: Color = rgba(1.0, 0.76, 0.03, 1.0);

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn timestamp(ns: u64) -> Option<Timestamp> {
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    Some(Timestamp::new(sec, (ns % 1_000_000_000) as u32))
}

fn pose(x: f64, y: f64, z: f64, orientation: Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(orientation),
    })
}

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// The rotation that turns +z onto the unit vector `d` (the half-way quaternion).
fn z_onto(d: [f64; 3]) -> Quaternion {
    let (x, y, w) = (-d[1], d[0], 1.0 + d[2]);
    let n = (x * x + y * y + w * w).sqrt();
    if n < 1e-12 {
        // d = −z: half a turn about x.
        return Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
    }
    Quaternion {
        x: x / n,
        y: y / n,
        z: 0.0,
        w: w / n,
    }
}

/// A circle of `radius` about (cx, cy) in the plane z.
fn circle(cx: f64, cy: f64, z: f64, radius: f64, thickness: f64, color: Color) -> LinePrimitive {
    let points = (0..CIRCLE_POINTS)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / CIRCLE_POINTS as f64;
            Point3 {
                x: cx + radius * a.cos(),
                y: cy + radius * a.sin(),
                z,
            }
        })
        .collect();
    LinePrimitive {
        r#type: line_primitive::Type::LineLoop as i32,
        pose: pose(0.0, 0.0, 0.0, IDENTITY),
        thickness,
        scale_invariant: true,
        points,
        color: Some(color),
        ..Default::default()
    }
}

fn entity(frame: &str, id: &str, time_ns: u64) -> SceneEntity {
    SceneEntity {
        timestamp: timestamp(time_ns),
        frame_id: frame.to_string(),
        id: id.to_string(),
        ..Default::default()
    }
}

impl SceneBuilder {
    /// A builder for `geometry` that keeps `trail_s` of each journal's orbit.
    pub fn new(geometry: SceneGeometry, trail_s: f64) -> Self {
        Self {
            geometry,
            trail: Default::default(),
            trail_ns: (trail_s.max(0.0) * 1e9) as u64,
        }
    }

    /// The geometry drawn.
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// Adds a state to the trails (every state sample, not only those drawn).
    pub fn push(&mut self, input: &SceneInput) {
        for (trail, xy) in self.trail.iter_mut().zip(input.journal_xy_m) {
            // A time going back is a new run (a replay seek): start the trail again.
            if trail.back().is_some_and(|&(t, _)| t > input.time_ns) {
                trail.clear();
            }
            trail.push_back((input.time_ns, xy));
            while trail
                .front()
                .is_some_and(|&(t, _)| t + self.trail_ns < input.time_ns)
            {
                trail.pop_front();
            }
        }
    }

    /// Forgets the trails (after a seek).
    pub fn clear(&mut self) {
        self.trail.iter_mut().for_each(VecDeque::clear);
    }

    /// The machine scene at `input`: the shaft between the two journals, each bearing's
    /// inner-race bore (red while in contact) and outer race, and each damper's bore.
    pub fn machine(&self, input: &SceneInput) -> SceneUpdate {
        let g = &self.geometry;
        let k = g.magnification;
        let t = input.time_ns;
        let [za, zb] = g.bearing_z_m;
        let [ja, jb] = input.journal_xy_m;
        // The shaft as the line through the two journal centres, displacements magnified.
        let slope = [
            k * (jb[0] - ja[0]) / (zb - za),
            k * (jb[1] - ja[1]) / (zb - za),
        ];
        let centre_at = |z: f64| {
            [
                k * ja[0] + slope[0] * (z - za),
                k * ja[1] + slope[1] * (z - za),
            ]
        };
        let n = (1.0 + slope[0] * slope[0] + slope[1] * slope[1]).sqrt();
        let axis = z_onto([slope[0] / n, slope[1] / n, 1.0 / n]);
        let body = |z0: f64, z1: f64, diameter: f64, color: Color| {
            let zc = 0.5 * (z0 + z1);
            let [x, y] = centre_at(zc);
            CylinderPrimitive {
                pose: pose(x, y, zc, axis),
                size: Some(Vector3 {
                    x: diameter,
                    y: diameter,
                    z: (z1 - z0) * n,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(color),
            }
        };
        let mut rotor = entity(MACHINE_FRAME, "rotor", t);
        rotor.cylinders = g
            .shaft
            .iter()
            .map(|&(z0, z1, d)| body(z0, z1, d, STEEL))
            .chain(
                g.disks
                    .iter()
                    .map(|&(z, w, d)| body(z - w / 2.0, z + w / 2.0, d, GREY)),
            )
            .collect();
        // A mark on the journal at the spin angle, so the spin shows.
        rotor.spheres = (0..BEARINGS)
            .map(|b| {
                let z = g.bearing_z_m[b];
                let [x, y] = centre_at(z);
                let r = g.journal_radius_m;
                SpherePrimitive {
                    pose: pose(
                        x + r * input.spin_angle_rad.cos(),
                        y + r * input.spin_angle_rad.sin(),
                        z,
                        IDENTITY,
                    ),
                    size: Some(Vector3 {
                        x: 0.2 * r,
                        y: 0.2 * r,
                        z: 0.2 * r,
                    }),
                    color: Some(TRAIL),
                }
            })
            .collect();
        let mut entities = vec![rotor];
        for b in 0..BEARINGS {
            let z = g.bearing_z_m[b];
            let [ox, oy] = [k * input.outer_xy_m[b][0], k * input.outer_xy_m[b][1]];
            let mut e = entity(MACHINE_FRAME, ["bearing_a", "bearing_b"][b], t);
            let race = if input.contact[b] { CONTACT } else { RACE };
            e.lines.push(circle(
                ox,
                oy,
                z,
                g.journal_radius_m + k * g.clearance_m,
                4.0,
                race,
            ));
            e.cylinders.push(CylinderPrimitive {
                pose: pose(ox, oy, z, IDENTITY),
                size: Some(Vector3 {
                    x: 2.0 * g.outer_radius_m,
                    y: 2.0 * g.outer_radius_m,
                    z: g.bearing_width_m,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(Color { a: 0.35, ..race }),
            });
            if let Some(c) = g.damper_clearance_m {
                e.lines
                    .push(circle(0.0, 0.0, z, g.outer_radius_m + k * c, 2.0, DAMPER));
            }
            e.texts.push(TextPrimitive {
                pose: pose(0.0, g.outer_radius_m * 1.6, z, IDENTITY),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: Some(GREY),
                text: ["A", "B"][b].to_string(),
            });
            entities.push(e);
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities,
        }
    }

    /// The orbit scene of bearing `b`: its clearance circle about the outer race's centre, the
    /// damper's clearance circle about the housing's, the journal's trail and where it is now.
    pub fn orbit(&self, b: usize, input: &SceneInput) -> SceneUpdate {
        let g = &self.geometry;
        let s = ORBIT_SCALE;
        let frame = ORBIT_FRAMES[b];
        let mut e = entity(frame, "orbit", input.time_ns);
        let [ox, oy] = input.outer_xy_m[b];
        let race = if input.contact[b] { CONTACT } else { RACE };
        e.lines
            .push(circle(s * ox, s * oy, 0.0, s * g.clearance_m, 3.0, race));
        if let Some(c) = g.damper_clearance_m {
            e.lines.push(circle(0.0, 0.0, 0.0, s * c, 2.0, DAMPER));
        }
        e.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: pose(0.0, 0.0, 0.0, IDENTITY),
            thickness: 2.0,
            scale_invariant: true,
            points: self.trail[b]
                .iter()
                .map(|&(_, [x, y])| Point3 {
                    x: s * x,
                    y: s * y,
                    z: 0.0,
                })
                .collect(),
            color: Some(TRAIL),
            ..Default::default()
        });
        let [jx, jy] = input.journal_xy_m[b];
        let dot = 0.06 * s * g.clearance_m;
        e.spheres.push(SpherePrimitive {
            pose: pose(s * jx, s * jy, 0.0, IDENTITY),
            size: Some(Vector3 {
                x: dot,
                y: dot,
                z: dot,
            }),
            color: Some(race),
        });
        e.texts.push(TextPrimitive {
            pose: pose(0.0, 1.15 * s * g.clearance_m, 0.0, IDENTITY),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Some(GREY),
            text: format!(
                "bearing {} at {:.0} rpm",
                ["A", "B"][b],
                input.spin_speed_rpm
            ),
        });
        SceneUpdate {
            deletions: Vec::new(),
            entities: vec![e],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> SceneBuilder {
        let config = MachineConfig::paper().expect("the paper's machine");
        SceneBuilder::new(SceneGeometry::of(&config).expect("bearings"), 0.05)
    }

    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        // v' = v + 2w (u × v) + 2 u × (u × v), u = (x, y, z).
        let u = [q.x, q.y, q.z];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let t = cross(u, v);
        let t2 = cross(u, t);
        std::array::from_fn(|i| v[i] + 2.0 * q.w * t[i] + 2.0 * t2[i])
    }

    #[test]
    fn the_half_way_quaternion_turns_z_onto_the_axis() {
        for d in [
            [0.0, 0.0, 1.0],
            [0.6, 0.0, 0.8],
            [0.0, -0.28, 0.96],
            [0.36, 0.48, 0.8],
            [0.0, 0.0, -1.0],
        ] {
            let q = z_onto(d);
            let norm = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
            assert!((norm - 1.0).abs() < 1e-12);
            let r = rotate(&q, [0.0, 0.0, 1.0]);
            for i in 0..3 {
                assert!((r[i] - d[i]).abs() < 1e-12, "{d:?} -> {r:?}");
            }
        }
    }

    #[test]
    fn a_journal_touches_its_drawn_bore_exactly_at_the_clearance() {
        let b = paper();
        let g = b.geometry().clone();
        let c = g.clearance_m;
        // At |e| = c along any direction, the journal's drawn edge reaches the bore's circle.
        for angle in [0.0_f64, 1.0, 2.5, 4.0] {
            let e = [c * angle.cos(), c * angle.sin()];
            let input = SceneInput {
                journal_xy_m: [e, [0.0; 2]],
                contact: [true, false],
                ..Default::default()
            };
            let scene = b.machine(&input);
            let bearing = &scene.entities[1];
            let bore = &bearing.lines[0];
            let p = bore.points[0];
            let bore_radius = p.x.hypot(p.y - 0.0);
            let reach = g.magnification * e[0].hypot(e[1]) + g.journal_radius_m;
            assert!(
                (bore_radius - reach).abs() < 1e-12,
                "{bore_radius} vs {reach}"
            );
            assert_eq!(bore.color, Some(CONTACT));
            assert_eq!(scene.entities[2].lines[0].color, Some(RACE));
        }
        // The clearance is drawn as a quarter of the journal's radius.
        assert!((g.magnification * c - CLEARANCE_SHOWN * g.journal_radius_m).abs() < 1e-15);
    }

    #[test]
    fn the_shaft_runs_through_both_drawn_journal_centres() {
        let b = paper();
        let g = b.geometry().clone();
        let k = g.magnification;
        let input = SceneInput {
            journal_xy_m: [[40e-6, -10e-6], [-25e-6, 30e-6]],
            ..Default::default()
        };
        let rotor = &b.machine(&input).entities[0];
        let [za, zb] = g.bearing_z_m;
        // Each section's centre lies on the line through the two magnified journal centres, and
        // its axis is that line's direction.
        let dir = {
            let d = [
                k * (input.journal_xy_m[1][0] - input.journal_xy_m[0][0]),
                k * (input.journal_xy_m[1][1] - input.journal_xy_m[0][1]),
                zb - za,
            ];
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            d.map(|x| x / n)
        };
        assert_eq!(rotor.cylinders.len(), g.shaft.len() + g.disks.len());
        let total: f64 = rotor.cylinders[..g.shaft.len()]
            .iter()
            .map(|c| c.size.expect("size").z * dir[2])
            .sum();
        assert!((total - g.shaft.last().expect("sections").1).abs() < 1e-12);
        for cyl in &rotor.cylinders {
            let pose = cyl.pose.expect("pose");
            let p = pose.position.expect("position");
            let s = (p.z - za) / (zb - za);
            let want = [
                k * (input.journal_xy_m[0][0]
                    + s * (input.journal_xy_m[1][0] - input.journal_xy_m[0][0])),
                k * (input.journal_xy_m[0][1]
                    + s * (input.journal_xy_m[1][1] - input.journal_xy_m[0][1])),
            ];
            assert!((p.x - want[0]).abs() < 1e-12 && (p.y - want[1]).abs() < 1e-12);
            let axis = rotate(&pose.orientation.expect("orientation"), [0.0, 0.0, 1.0]);
            for i in 0..3 {
                assert!((axis[i] - dir[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_orbit_trail_keeps_its_window_and_starts_over_when_time_goes_back() {
        let mut b = paper();
        let ms = 1_000_000;
        for i in 0..200u64 {
            b.push(&SceneInput {
                time_ns: i * ms,
                journal_xy_m: [[i as f64 * 1e-6, 0.0], [0.0; 2]],
                ..Default::default()
            });
        }
        // 50 ms of 1 ms samples, both ends kept.
        let last = SceneInput {
            time_ns: 199 * ms,
            journal_xy_m: [[199e-6, 0.0], [0.0; 2]],
            ..Default::default()
        };
        let orbit = b.orbit(0, &last);
        let trail = &orbit.entities[0].lines.last().expect("trail").points;
        assert_eq!(trail.len(), 51);
        assert!((trail[0].x - 149e-6 * ORBIT_SCALE).abs() < 1e-12);
        let sphere = orbit.entities[0].spheres[0].pose.expect("pose");
        assert!((sphere.position.expect("at").x - 199e-6 * ORBIT_SCALE).abs() < 1e-12);
        b.push(&SceneInput::default());
        assert_eq!(
            b.orbit(0, &SceneInput::default()).entities[0]
                .lines
                .last()
                .expect("trail")
                .points
                .len(),
            1
        );
    }
}
