//! The `[auxiliary_bearing]` section: the angular-contact ball bearings the rotor drops onto
//! (paper, Table 4) and how their outer races are supported.

use serde::{Deserialize, Serialize};

use super::{Invalid, RotorConfig, finite, non_negative, positive};

/// Geometry and material of one angular-contact ball bearing (both bearings are alike).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BallBearingConfig {
    /// Bore (inner-race inner) diameter.
    pub bore_diameter_m: f64,
    /// Outer-race outer diameter.
    pub outer_diameter_m: f64,
    /// Axial width.
    pub width_m: f64,
    /// Pitch diameter d_m.
    pub pitch_diameter_m: f64,
    /// Ball diameter D.
    pub ball_diameter_m: f64,
    /// Number of balls z.
    pub ball_count: usize,
    /// Unloaded contact angle α₀.
    pub contact_angle_deg: f64,
    /// Inner groove radius over ball diameter, f_i = r_i/D.
    pub inner_conformity: f64,
    /// Outer groove radius over ball diameter, f_e = r_e/D.
    pub outer_conformity: f64,
    /// Young's modulus of races and balls.
    pub young_modulus_pa: f64,
    /// Poisson's ratio of races and balls.
    pub poisson_ratio: f64,
    /// Density of races and balls.
    pub density_kg_m3: f64,
}

/// The lumped thermal network of each bearing (eq. 43-51; masses of races and balls come from
/// the bearing geometry).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalConfig {
    /// Specific heat of races, balls, housing and shaft.
    pub specific_heat_j_kg_k: f64,
    /// Linear thermal expansion coefficient ξ of races and balls (eq. 49-51).
    pub expansion_1_k: f64,
    /// Conductance inner race ↔ ball set (all balls).
    pub inner_ball_conductance_w_k: f64,
    /// Conductance ball set ↔ outer race.
    pub ball_outer_conductance_w_k: f64,
    /// Conductance outer race ↔ housing when the race sits in its seat (no damper).
    pub seat_conductance_w_k: f64,
    /// Thermal conductivity of the damper oil k_sfd (eq. 47).
    pub oil_conductivity_w_m_k: f64,
    /// Mass of the housing lump (damper journal, squirrel cage, seat).
    pub housing_mass_kg: f64,
    /// Radius of the housing seat r_h (eq. 49).
    pub housing_radius_m: f64,
    /// Conductance housing ↔ ambient.
    pub housing_ambient_conductance_w_k: f64,
    /// Mass of the shaft-journal lump.
    pub shaft_mass_kg: f64,
    /// Conductance shaft journal ↔ ambient (along the rotor).
    pub shaft_ambient_conductance_w_k: f64,
}

impl ThermalConfig {
    fn validate(&self, key: &str) -> Result<(), Invalid> {
        for (name, v) in [
            ("specific_heat_j_kg_k", self.specific_heat_j_kg_k),
            ("housing_mass_kg", self.housing_mass_kg),
            ("housing_radius_m", self.housing_radius_m),
            ("shaft_mass_kg", self.shaft_mass_kg),
            ("oil_conductivity_w_m_k", self.oil_conductivity_w_m_k),
        ] {
            positive(&format!("{key}.{name}"), v)?;
        }
        for (name, v) in [
            ("expansion_1_k", self.expansion_1_k),
            (
                "inner_ball_conductance_w_k",
                self.inner_ball_conductance_w_k,
            ),
            (
                "ball_outer_conductance_w_k",
                self.ball_outer_conductance_w_k,
            ),
            ("seat_conductance_w_k", self.seat_conductance_w_k),
            (
                "housing_ambient_conductance_w_k",
                self.housing_ambient_conductance_w_k,
            ),
            (
                "shaft_ambient_conductance_w_k",
                self.shaft_ambient_conductance_w_k,
            ),
        ] {
            non_negative(&format!("{key}.{name}"), v)?;
        }
        Ok(())
    }
}

/// The axial load F_a of the load torque T_dl = f₁ F_β d_m (eq. 28-29).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DragAxialLoad {
    /// The load applied to the bearing from outside (`applied_axial_load_n`), as in Palmgren's
    /// and Harris's load torque, where F_a and F_r are the bearing's external loads (Harris &
    /// Kotzalas, *Essential Concepts of Bearing Technology*, §11.2: M_l = f₁ F_β d_m).
    #[default]
    Applied,
    /// The axial component Σ Q_i sin α_i of the balls' inner-contact loads, centrifugal
    /// wedging included: the load the contacts carry, not one applied to the bearing.
    BallSet,
}

/// The auxiliary bearings and the rotor–inner-race contact.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AuxiliaryBearingConfig {
    /// Axial positions of the two bearings on the rotor; each must be at a node.
    pub positions_m: Vec<f64>,
    /// Radial air gap between the levitated rotor journal and the inner-race bore.
    pub radial_clearance_m: f64,
    /// Stiffness of the squirrel cage that carries each outer race (isotropic).
    pub support_stiffness_n_m: f64,
    /// Static friction coefficient μ_s of the rotor–inner-race contact (eq. 39).
    pub static_friction: f64,
    /// Dynamic friction coefficient μ_d of the rotor–inner-race contact (eq. 39).
    pub dynamic_friction: f64,
    /// Steepness ε_f of the Stribeck law's arctan (eq. 39).
    pub stribeck_steepness_s_m: f64,
    /// Rate δ_f at which static friction falls to dynamic (eq. 39).
    pub stribeck_decay_s_m: f64,
    /// Ball–race friction coefficient for the surface shear stress (eq. 55).
    pub ball_race_friction: f64,
    /// Hertzian damping factor β of the contact laws (eq. 23, 24, 36).
    pub contact_damping_s_m: f64,
    /// Kinematic viscosity ν₀ of the bearing lubricant, for Palmgren's viscous drag (eq. 30-31).
    pub lubricant_viscosity_cst: f64,
    /// Palmgren's lubrication factor f₀ (Table 3).
    pub drag_factor_f0: f64,
    /// Which axial load F_a the load torque of eq. 28-29 takes.
    #[serde(default)]
    pub drag_axial_load: DragAxialLoad,
    /// The axial load applied to each bearing from outside (a thrust or a preload), for
    /// `drag_axial_load = "applied"`.
    #[serde(default)]
    pub applied_axial_load_n: f64,
    /// Basic static load rating C_s (eq. 29).
    pub static_load_rating_n: f64,
    /// Inner-race segments for the fatigue count (eq. 56).
    pub fatigue_segments: usize,
    /// Ambient temperature.
    pub ambient_temperature_c: f64,
    /// The bearing itself.
    pub bearing: BallBearingConfig,
    /// Its thermal network.
    pub thermal: ThermalConfig,
}

impl BallBearingConfig {
    fn validate(&self, key: &str) -> Result<(), Invalid> {
        for (name, v) in [
            ("bore_diameter_m", self.bore_diameter_m),
            ("outer_diameter_m", self.outer_diameter_m),
            ("width_m", self.width_m),
            ("pitch_diameter_m", self.pitch_diameter_m),
            ("ball_diameter_m", self.ball_diameter_m),
            ("young_modulus_pa", self.young_modulus_pa),
            ("density_kg_m3", self.density_kg_m3),
        ] {
            positive(&format!("{key}.{name}"), v)?;
        }
        if !(self.bore_diameter_m < self.pitch_diameter_m
            && self.pitch_diameter_m < self.outer_diameter_m)
        {
            return Err(Invalid::new(
                format!("{key}.pitch_diameter_m"),
                format!(
                    "{} m must lie between bore_diameter_m {} m and outer_diameter_m {} m",
                    self.pitch_diameter_m, self.bore_diameter_m, self.outer_diameter_m
                ),
            ));
        }
        let radial_room_m = (self.outer_diameter_m - self.bore_diameter_m) / 2.0;
        if self.ball_diameter_m >= radial_room_m {
            return Err(Invalid::new(
                format!("{key}.ball_diameter_m"),
                format!(
                    "{} m does not fit in the radial section of {radial_room_m} m",
                    self.ball_diameter_m
                ),
            ));
        }
        if self.ball_count < 3 {
            return Err(Invalid::new(
                format!("{key}.ball_count"),
                format!("needs at least 3 balls, got {}", self.ball_count),
            ));
        }
        let pitch_circle_m = std::f64::consts::PI * self.pitch_diameter_m;
        if self.ball_count as f64 * self.ball_diameter_m >= pitch_circle_m {
            return Err(Invalid::new(
                format!("{key}.ball_count"),
                format!(
                    "{} balls of {} m do not fit on a pitch circle of {pitch_circle_m:.4} m",
                    self.ball_count, self.ball_diameter_m
                ),
            ));
        }
        if !(0.0..90.0).contains(&self.contact_angle_deg) {
            return Err(Invalid::new(
                format!("{key}.contact_angle_deg"),
                format!("must be in [0, 90), got {}", self.contact_angle_deg),
            ));
        }
        for (name, f) in [
            ("inner_conformity", self.inner_conformity),
            ("outer_conformity", self.outer_conformity),
        ] {
            if !(f > 0.5 && f < 1.0) {
                return Err(Invalid::new(
                    format!("{key}.{name}"),
                    format!("groove radius over ball diameter must be in (0.5, 1), got {f}"),
                ));
            }
        }
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(Invalid::new(
                format!("{key}.poisson_ratio"),
                format!("must be in (-1, 0.5), got {}", self.poisson_ratio),
            ));
        }
        Ok(())
    }
}

impl AuxiliaryBearingConfig {
    pub(crate) fn validate(&self, key: &str, rotor: &RotorConfig) -> Result<(), Invalid> {
        self.bearing.validate(&format!("{key}.bearing"))?;
        self.thermal.validate(&format!("{key}.thermal"))?;
        if self.thermal.housing_radius_m * 2.0 < self.bearing.outer_diameter_m {
            return Err(Invalid::new(
                format!("{key}.thermal.housing_radius_m"),
                format!(
                    "{} m is inside the bearing's outer radius {} m",
                    self.thermal.housing_radius_m,
                    self.bearing.outer_diameter_m / 2.0
                ),
            ));
        }
        positive(
            &format!("{key}.radial_clearance_m"),
            self.radial_clearance_m,
        )?;
        let bore_radius_m = self.bearing.bore_diameter_m / 2.0;
        if self.radial_clearance_m >= bore_radius_m {
            return Err(Invalid::new(
                format!("{key}.radial_clearance_m"),
                format!(
                    "{} m must be smaller than the bore radius {bore_radius_m} m",
                    self.radial_clearance_m
                ),
            ));
        }
        if self.positions_m.is_empty() {
            return Err(Invalid::new(
                format!("{key}.positions_m"),
                "needs at least one bearing position",
            ));
        }
        let journal_diameter_m = self.bearing.bore_diameter_m - 2.0 * self.radial_clearance_m;
        let z = rotor.node_positions_m();
        for (i, &p) in self.positions_m.iter().enumerate() {
            let k = format!("{key}.positions_m[{i}]");
            let node = rotor.require_node(&k, p)?;
            // The journal is the shaft element(s) meeting at the node.
            let diameters = element_diameters_at_node(rotor, node);
            if !diameters
                .iter()
                .any(|d| (d - journal_diameter_m).abs() <= 1e-6)
            {
                return Err(Invalid::new(
                    k,
                    format!(
                        "the shaft at {p} m (node {node}, z = {:.6} m) has outer diameter {:?} m, but the bearing bore \
                         {} m less twice the radial clearance {} m needs a journal of {journal_diameter_m:.6} m",
                        z[node], diameters, self.bearing.bore_diameter_m, self.radial_clearance_m
                    ),
                ));
            }
        }
        positive(
            &format!("{key}.support_stiffness_n_m"),
            self.support_stiffness_n_m,
        )?;
        non_negative(
            &format!("{key}.applied_axial_load_n"),
            self.applied_axial_load_n,
        )?;
        non_negative(&format!("{key}.static_friction"), self.static_friction)?;
        non_negative(&format!("{key}.dynamic_friction"), self.dynamic_friction)?;
        if self.dynamic_friction > self.static_friction {
            return Err(Invalid::new(
                format!("{key}.dynamic_friction"),
                format!(
                    "{} exceeds static_friction {}",
                    self.dynamic_friction, self.static_friction
                ),
            ));
        }
        positive(
            &format!("{key}.stribeck_steepness_s_m"),
            self.stribeck_steepness_s_m,
        )?;
        non_negative(
            &format!("{key}.stribeck_decay_s_m"),
            self.stribeck_decay_s_m,
        )?;
        non_negative(
            &format!("{key}.ball_race_friction"),
            self.ball_race_friction,
        )?;
        if self.fatigue_segments == 0 {
            return Err(Invalid::new(
                format!("{key}.fatigue_segments"),
                "must be at least 1",
            ));
        }
        finite(
            &format!("{key}.ambient_temperature_c"),
            self.ambient_temperature_c,
        )?;
        if self.ambient_temperature_c < -273.15 {
            return Err(Invalid::new(
                format!("{key}.ambient_temperature_c"),
                "is below absolute zero",
            ));
        }
        Ok(())
    }
}

/// Outer diameters of the elements that meet at a node (one at the ends, two inside).
fn element_diameters_at_node(rotor: &RotorConfig, node: usize) -> Vec<f64> {
    let per_element: Vec<f64> = rotor
        .sections
        .iter()
        .flat_map(|s| std::iter::repeat_n(s.outer_diameter_m, s.elements.max(1)))
        .collect();
    let mut out = Vec::new();
    if node > 0 {
        out.push(per_element[node - 1]);
    }
    if node < per_element.len() {
        out.push(per_element[node]);
    }
    out
}
