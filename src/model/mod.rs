//! Pure physics. Nothing here knows of threads, CAN, clocks or files.

pub mod amb;
pub mod ball_bearing;
pub mod contact;
pub mod fatigue;
pub mod rotor;
pub mod sfd;
pub mod thermal;

/// Converts a speed in rpm to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

/// Converts a speed in rad/s to rpm.
pub fn rad_s_to_rpm(rad_s: f64) -> f64 {
    rad_s * 30.0 / std::f64::consts::PI
}
