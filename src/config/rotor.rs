//! The `[rotor]` section: shaft sections, material, rigid disks, unbalance and linear supports.

use serde::{Deserialize, Serialize};

use super::{Invalid, finite, non_negative, positive};

/// Axial positions that should coincide with a node may differ from it by this much.
pub const NODE_POSITION_TOLERANCE_M: f64 = 1e-9;

/// Isotropic linear-elastic shaft material.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Young's modulus E.
    pub young_modulus_pa: f64,
    /// Shear modulus G.
    pub shear_modulus_pa: f64,
    /// Density ρ.
    pub density_kg_m3: f64,
}

/// A run of equal Timoshenko elements of one cross-section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SectionConfig {
    /// Axial length of the whole section.
    pub length_m: f64,
    /// Outer diameter.
    pub outer_diameter_m: f64,
    /// Bore diameter (0 for a solid shaft).
    #[serde(default)]
    pub inner_diameter_m: f64,
    /// Number of equal elements the section is split into.
    #[serde(default = "one")]
    pub elements: usize,
}

fn one() -> usize {
    1
}

/// A rigid disk at a node: from its geometry (and the shaft material's density unless
/// `density_kg_m3` is given), or from explicit mass properties.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DiskConfig {
    /// Free-text label, e.g. "impeller".
    #[serde(default)]
    pub name: String,
    /// Axial position; must coincide with a node.
    pub position_m: f64,
    /// Axial width (geometric disk).
    pub width_m: Option<f64>,
    /// Outer diameter (geometric disk).
    pub outer_diameter_m: Option<f64>,
    /// Bore diameter (geometric disk).
    pub inner_diameter_m: Option<f64>,
    /// Density of a geometric disk, when not the shaft's.
    pub density_kg_m3: Option<f64>,
    /// Mass (explicit disk).
    pub mass_kg: Option<f64>,
    /// Polar moment of inertia about the spin axis (explicit disk).
    pub polar_inertia_kg_m2: Option<f64>,
    /// Diametral (transverse) moment of inertia (explicit disk).
    pub diametral_inertia_kg_m2: Option<f64>,
}

/// A point mass unbalance at a node.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct UnbalanceConfig {
    /// Axial position; must coincide with a node.
    pub position_m: f64,
    /// Mass times eccentricity.
    pub magnitude_kg_m: f64,
    /// Angle of the heavy spot from the x axis at spin angle zero.
    #[serde(default)]
    pub phase_deg: f64,
}

/// A linear support between a node and ground, with cross-coupling and damping.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SupportConfig {
    /// Free-text label, e.g. "squirrel cage A".
    #[serde(default)]
    pub name: String,
    /// Axial position; must coincide with a node.
    pub position_m: f64,
    /// Direct stiffness in x.
    #[serde(default)]
    pub kxx_n_m: f64,
    /// Direct stiffness in y.
    #[serde(default)]
    pub kyy_n_m: f64,
    /// Cross-coupled stiffness: force in x per displacement in y.
    #[serde(default)]
    pub kxy_n_m: f64,
    /// Cross-coupled stiffness: force in y per displacement in x.
    #[serde(default)]
    pub kyx_n_m: f64,
    /// Direct damping in x.
    #[serde(default)]
    pub cxx_n_s_m: f64,
    /// Direct damping in y.
    #[serde(default)]
    pub cyy_n_s_m: f64,
    /// Cross-coupled damping: force in x per velocity in y.
    #[serde(default)]
    pub cxy_n_s_m: f64,
    /// Cross-coupled damping: force in y per velocity in x.
    #[serde(default)]
    pub cyx_n_s_m: f64,
}

/// The rotor.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RotorConfig {
    /// Spin speed at the moment the magnetic bearings let go.
    pub drop_speed_rpm: f64,
    /// Magnitude of gravity, acting along −y.
    #[serde(default = "standard_gravity")]
    pub gravity_m_s2: f64,
    /// Shaft material.
    pub material: MaterialConfig,
    /// Shaft sections from the left end (z = 0) to the right.
    pub sections: Vec<SectionConfig>,
    /// Rigid disks.
    #[serde(default)]
    pub disks: Vec<DiskConfig>,
    /// Mass unbalances.
    #[serde(default)]
    pub unbalances: Vec<UnbalanceConfig>,
    /// Linear supports used for modal analysis (e.g. the squirrel cages at the auxiliary bearings).
    #[serde(default)]
    pub supports: Vec<SupportConfig>,
}

fn standard_gravity() -> f64 {
    9.80665
}

impl RotorConfig {
    /// Turns every unbalance by `phase_deg`: the same rotor at another angle (the rotor's angle
    /// at power loss of a drop).
    pub fn turn_unbalances(&mut self, phase_deg: f64) {
        for u in &mut self.unbalances {
            u.phase_deg += phase_deg;
        }
    }

    /// Axial positions of the nodes, from z = 0.
    pub fn node_positions_m(&self) -> Vec<f64> {
        let mut z = vec![0.0];
        let mut at = 0.0;
        for s in &self.sections {
            let n = s.elements.max(1);
            let le = s.length_m / n as f64;
            for _ in 0..n {
                at += le;
                z.push(at);
            }
        }
        z
    }

    /// Total shaft length.
    pub fn length_m(&self) -> f64 {
        self.sections.iter().map(|s| s.length_m).sum()
    }

    /// Index of the node at `position_m`, if there is one.
    pub fn node_at(&self, position_m: f64) -> Option<usize> {
        self.node_positions_m().iter().position(|z| {
            (z - position_m).abs() <= NODE_POSITION_TOLERANCE_M.max(1e-9 * self.length_m())
        })
    }

    /// Node index for a key, or an error naming the key and the nearest nodes.
    pub(crate) fn require_node(&self, key: &str, position_m: f64) -> Result<usize, Invalid> {
        finite(key, position_m)?;
        self.node_at(position_m).ok_or_else(|| {
            let nodes: Vec<String> = self
                .node_positions_m()
                .iter()
                .map(|z| format!("{z:.6}"))
                .collect();
            Invalid::new(
                key,
                format!(
                    "{position_m} m is not at a node; nodes are at [{}] m",
                    nodes.join(", ")
                ),
            )
        })
    }

    pub(crate) fn validate(&self, key: &str) -> Result<(), Invalid> {
        positive(&format!("{key}.drop_speed_rpm"), self.drop_speed_rpm)?;
        non_negative(&format!("{key}.gravity_m_s2"), self.gravity_m_s2)?;
        let m = &self.material;
        positive(
            &format!("{key}.material.young_modulus_pa"),
            m.young_modulus_pa,
        )?;
        positive(
            &format!("{key}.material.shear_modulus_pa"),
            m.shear_modulus_pa,
        )?;
        positive(&format!("{key}.material.density_kg_m3"), m.density_kg_m3)?;
        let poisson = m.young_modulus_pa / (2.0 * m.shear_modulus_pa) - 1.0;
        if !(-1.0..0.5).contains(&poisson) {
            return Err(Invalid::new(
                format!("{key}.material.shear_modulus_pa"),
                format!("implies Poisson's ratio E/(2G) - 1 = {poisson:.3}, outside (-1, 0.5)"),
            ));
        }
        if self.sections.is_empty() {
            return Err(Invalid::new(
                format!("{key}.sections"),
                "needs at least one section",
            ));
        }
        for (i, s) in self.sections.iter().enumerate() {
            let k = format!("{key}.sections[{i}]");
            positive(&format!("{k}.length_m"), s.length_m)?;
            positive(&format!("{k}.outer_diameter_m"), s.outer_diameter_m)?;
            non_negative(&format!("{k}.inner_diameter_m"), s.inner_diameter_m)?;
            if s.inner_diameter_m >= s.outer_diameter_m {
                return Err(Invalid::new(
                    format!("{k}.inner_diameter_m"),
                    format!(
                        "{} m must be smaller than outer_diameter_m {} m",
                        s.inner_diameter_m, s.outer_diameter_m
                    ),
                ));
            }
            if s.elements == 0 || s.elements > 10_000 {
                return Err(Invalid::new(
                    format!("{k}.elements"),
                    format!("must be 1 to 10000, got {}", s.elements),
                ));
            }
        }
        for (i, d) in self.disks.iter().enumerate() {
            d.validate(&format!("{key}.disks[{i}]"), self)?;
        }
        for (i, u) in self.unbalances.iter().enumerate() {
            let k = format!("{key}.unbalances[{i}]");
            self.require_node(&format!("{k}.position_m"), u.position_m)?;
            non_negative(&format!("{k}.magnitude_kg_m"), u.magnitude_kg_m)?;
            finite(&format!("{k}.phase_deg"), u.phase_deg)?;
        }
        for (i, s) in self.supports.iter().enumerate() {
            s.validate(&format!("{key}.supports[{i}]"), self)?;
        }
        Ok(())
    }
}

impl DiskConfig {
    fn validate(&self, key: &str, rotor: &RotorConfig) -> Result<(), Invalid> {
        rotor.require_node(&format!("{key}.position_m"), self.position_m)?;
        let geometric = [
            self.width_m,
            self.outer_diameter_m,
            self.inner_diameter_m,
            self.density_kg_m3,
        ];
        let explicit = [
            self.mass_kg,
            self.polar_inertia_kg_m2,
            self.diametral_inertia_kg_m2,
        ];
        let any_geometric = geometric.iter().any(Option::is_some);
        let any_explicit = explicit.iter().any(Option::is_some);
        match (any_geometric, any_explicit) {
            (true, true) => Err(Invalid::new(
                key,
                "give either geometry (width_m, outer_diameter_m, inner_diameter_m) or mass properties \
                 (mass_kg, polar_inertia_kg_m2, diametral_inertia_kg_m2), not both",
            )),
            (false, false) => Err(Invalid::new(
                key,
                "needs geometry (width_m, outer_diameter_m, inner_diameter_m) or mass properties \
                 (mass_kg, polar_inertia_kg_m2, diametral_inertia_kg_m2)",
            )),
            (true, false) => {
                let w = self
                    .width_m
                    .ok_or_else(|| Invalid::new(format!("{key}.width_m"), "missing"))?;
                let od = self
                    .outer_diameter_m
                    .ok_or_else(|| Invalid::new(format!("{key}.outer_diameter_m"), "missing"))?;
                let id = self.inner_diameter_m.unwrap_or(0.0);
                positive(&format!("{key}.width_m"), w)?;
                positive(&format!("{key}.outer_diameter_m"), od)?;
                non_negative(&format!("{key}.inner_diameter_m"), id)?;
                if id >= od {
                    return Err(Invalid::new(
                        format!("{key}.inner_diameter_m"),
                        format!("{id} m must be smaller than outer_diameter_m {od} m"),
                    ));
                }
                if let Some(rho) = self.density_kg_m3 {
                    positive(&format!("{key}.density_kg_m3"), rho)?;
                }
                Ok(())
            }
            (false, true) => {
                for (name, v) in [
                    ("mass_kg", self.mass_kg),
                    ("polar_inertia_kg_m2", self.polar_inertia_kg_m2),
                    ("diametral_inertia_kg_m2", self.diametral_inertia_kg_m2),
                ] {
                    let v = v.ok_or_else(|| Invalid::new(format!("{key}.{name}"), "missing"))?;
                    non_negative(&format!("{key}.{name}"), v)?;
                }
                Ok(())
            }
        }
    }

    /// Mass, polar and diametral inertia: explicit, or from the geometry of a uniform annulus
    /// (m = ρπw(do² − di²)/4, Ip = m(do² + di²)/8, Id = Ip/2 + mw²/12).
    pub fn mass_properties(&self, shaft_density_kg_m3: f64) -> (f64, f64, f64) {
        if let (Some(m), Some(ip), Some(id)) = (
            self.mass_kg,
            self.polar_inertia_kg_m2,
            self.diametral_inertia_kg_m2,
        ) {
            return (m, ip, id);
        }
        let w = self.width_m.unwrap_or(0.0);
        let od = self.outer_diameter_m.unwrap_or(0.0);
        let di = self.inner_diameter_m.unwrap_or(0.0);
        let rho = self.density_kg_m3.unwrap_or(shaft_density_kg_m3);
        let m = rho * std::f64::consts::PI * w * (od * od - di * di) / 4.0;
        let ip = m * (od * od + di * di) / 8.0;
        let id = ip / 2.0 + m * w * w / 12.0;
        (m, ip, id)
    }
}

impl SupportConfig {
    fn validate(&self, key: &str, rotor: &RotorConfig) -> Result<(), Invalid> {
        rotor.require_node(&format!("{key}.position_m"), self.position_m)?;
        for (name, v) in [
            ("kxx_n_m", self.kxx_n_m),
            ("kyy_n_m", self.kyy_n_m),
            ("cxx_n_s_m", self.cxx_n_s_m),
            ("cyy_n_s_m", self.cyy_n_s_m),
        ] {
            non_negative(&format!("{key}.{name}"), v)?;
        }
        for (name, v) in [
            ("kxy_n_m", self.kxy_n_m),
            ("kyx_n_m", self.kyx_n_m),
            ("cxy_n_s_m", self.cxy_n_s_m),
            ("cyx_n_s_m", self.cyx_n_s_m),
        ] {
            finite(&format!("{key}.{name}"), v)?;
        }
        Ok(())
    }
}
