//! The quasi-static ball set between each inner and outer race: its tables over the inner
//! race's speed, and its load, damping and rolling damping at a substep.

use super::*;

/// The quasi-static ball set ([`BallSetTable`]) at evenly spaced inner-race speeds (the balls'
/// centrifugal force softens the set as the cage speeds up), interpolated linearly in speed:
/// the radial load between the inner and outer races for the inner race's offset, with the
/// balls' contact damping as the offset changes and as the load zone turns against the cage.
#[derive(Debug, Clone, PartialEq)]
pub struct BallSetRows {
    /// 1 / the speed step and 1 / the deflection step: the lookup multiplies.
    per_speed_step_s_rad: f64,
    per_deflection_step_1_m: f64,
    rows: Vec<BallSetTable>,
    /// The rows' points interleaved, row after row, for the lookup inside the tables: each
    /// [radial load, rolling damping, radial damping, axial load] (the rows share a spacing).
    grid: Vec<[f64; 4]>,
    points: usize,
}

impl BallSetRows {
    /// Tables up to 200 µm at `rows` speeds from 0 to `max_speed_rad_s` (held beyond).
    pub fn new(bearing: &BallBearing, max_speed_rad_s: f64, rows: usize) -> Self {
        const POINTS: usize = 101;
        let rows = rows.max(2);
        let speed_step_rad_s = max_speed_rad_s / (rows - 1) as f64;
        let rows: Vec<BallSetTable> = (0..rows)
            .map(|k| bearing.ball_set_table(200e-6, POINTS, 2, k as f64 * speed_step_rad_s))
            .collect();
        Self {
            per_speed_step_s_rad: 1.0 / speed_step_rad_s,
            per_deflection_step_1_m: 1.0 / rows[0].step_m(),
            grid: rows.iter().flat_map(BallSetTable::points).collect(),
            points: POINTS,
            rows,
        }
    }

    /// The ball set at offset `deflection_m` with the inner race at `inner_speed_rad_s`; the load
    /// never negative (where the balls' centrifugal wedging leaves the table below zero near no
    /// offset, the races carry nothing, and nothing stiffens them). Inside the tables, the same
    /// interpolation as [`BallSetTable::sample`] on both rows, from the interleaved grid.
    pub fn at(&self, deflection_m: f64, inner_speed_rad_s: f64) -> BallSetSample {
        let last = self.rows.len() - 1;
        let x = (inner_speed_rad_s.abs() * self.per_speed_step_s_rad).min(last as f64);
        let k = (x as usize).min(last - 1);
        let f = x - k as f64;
        let mix = |p: f64, q: f64| p + (q - p) * f;
        let d = deflection_m.max(0.0) * self.per_deflection_step_1_m;
        let (a, b) = if deflection_m > 0.0 && d < (self.points - 1) as f64 {
            let j = d as usize;
            let g = d - j as f64;
            let at = |row: usize| {
                let p = &self.grid[row * self.points + j..row * self.points + j + 2];
                let lerp = |q: usize| p[0][q] * (1.0 - g) + p[1][q] * g;
                BallSetSample {
                    force_n: lerp(0),
                    stiffness_n_m: (p[1][0] - p[0][0]) * self.per_deflection_step_1_m,
                    radial_damping_n_s_m: lerp(2),
                    rolling_damping_n_m_s: lerp(1),
                    axial_n: lerp(3),
                }
            };
            (at(k), at(k + 1))
        } else {
            (
                self.rows[k].sample(deflection_m),
                self.rows[k + 1].sample(deflection_m),
            )
        };
        let force_n = mix(a.force_n, b.force_n);
        BallSetSample {
            force_n: force_n.max(0.0),
            stiffness_n_m: if force_n > 0.0 {
                mix(a.stiffness_n_m, b.stiffness_n_m)
            } else {
                0.0
            },
            radial_damping_n_s_m: mix(a.radial_damping_n_s_m, b.radial_damping_n_s_m),
            rolling_damping_n_m_s: mix(a.rolling_damping_n_m_s, b.rolling_damping_n_m_s),
            axial_n: mix(a.axial_n, b.axial_n),
        }
    }
}

impl ReducedModel {
    /// [`ball_set`](Self::ball_set) of a bearing's races as they are in its state.
    pub(super) fn ball_set_of(&self, bs: &BearingState) -> BallSetForce {
        self.ball_set(
            bs.inner_xy_m,
            bs.inner_v_m_s,
            bs.outer_xy_m,
            bs.outer_v_m_s,
            bs.inner_speed_rad_s,
        )
    }

    /// The ball set between an inner race and its outer race: the radial load along the races'
    /// offset with its radial damping, and the rolling damping D = ½ H (c_r ω_i − φ̇)² of the
    /// load direction turning at φ̇ against the cage at c_r ω_i, which pushes the inner race
    /// along t by H (c_r ω_i − φ̇)/δ and brakes its spin by H (c_r ω_i − φ̇) c_r.
    pub(super) fn ball_set(
        &self,
        i: [f64; 2],
        vi: [f64; 2],
        o: [f64; 2],
        vo: [f64; 2],
        inner_speed_rad_s: f64,
    ) -> BallSetForce {
        let d = [i[0] - o[0], i[1] - o[1]];
        let r = length(d);
        if r == 0.0 {
            return BallSetForce {
                axial_n: self.balls.at(0.0, inner_speed_rad_s).axial_n,
                ..BallSetForce::default()
            };
        }
        let p = self.balls.at(r, inner_speed_rad_s);
        let nrm = [d[0] / r, d[1] / r];
        let t = [-nrm[1], nrm[0]];
        let v = [vi[0] - vo[0], vi[1] - vo[1]];
        let rate = nrm[0] * v[0] + nrm[1] * v[1];
        let whirl_rad_s = (t[0] * v[0] + t[1] * v[1]) / r;
        let radial_n = if p.force_n > 0.0 {
            (p.force_n + p.radial_damping_n_s_m * rate).max(0.0)
        } else {
            0.0
        };
        let relative_rad_s = self.cage_ratio * inner_speed_rad_s - whirl_rad_s;
        let push_n = p.rolling_damping_n_m_s * relative_rad_s / r;
        BallSetForce {
            on_inner_n: [
                -radial_n * nrm[0] + push_n * t[0],
                -radial_n * nrm[1] + push_n * t[1],
            ],
            load_n: p.force_n,
            axial_n: p.axial_n,
            radial_n,
            radial_damping_n_s_m: p.radial_damping_n_s_m,
            rolling_damping_n_m_s: p.rolling_damping_n_m_s,
            stiffness_n_m: p.stiffness_n_m,
            deflection_m: r,
            nrm,
            rate_m_s: rate,
            relative_rad_s,
            inner_torque_n_m: -p.rolling_damping_n_m_s * relative_rad_s * self.cage_ratio,
        }
    }
}
