//! Differential-drive chassis model: two DC motors, propulsion wheels, separate encoder
//! wheels, the table's borders.
//!
//! # Modelling decisions
//!
//! - **Motors** (one per side): armature `L di/dt = V − R·i − kₑ·ω_motor`, torque
//!   `kₜ·i`, through a gear of ratio `G` to the propulsion wheel; Coulomb (smoothed) and
//!   viscous friction at the wheel. `V = duty × battery voltage`, the duty clamped to
//!   `[-1, 1]`: the battery voltage is the limit.
//! - **Body**: the propulsion wheels roll without slipping, so the state is the forward speed
//!   `v` and the angular speed `ω`; the motors' rotors and the wheels add their reflected
//!   inertia (`G²·J_rotor/r²`) to the mass matrix, which is diagonal for a symmetric robot.
//!   Generalised forces are `Jᵀ·τ` with `J` the wheel Jacobian (a nalgebra 2 × 2).
//! - **Integration**: fixed sub-steps (`substep_us`, default 50 µs, a tenth of the electrical
//!   time constant), the current implicit in `R` (stable for any sub-step), velocities then
//!   pose (midpoint heading). A call to [`Chassis::step`] integrates up to the given time in
//!   whole sub-steps plus one partial one, so results depend on the times given, not on a
//!   clock of the model's own.
//! - **Encoder wheels**: two non-driven wheels on the axle line `encoder_track_mm` apart
//!   (default 290 mm), `encoder_wheel_diameter_mm` (55 mm), `encoder_counts_per_rev`
//!   (14 400 quadrature counts). Each rolls the ground distance under it,
//!   `v ∓ ω·E/2`; the count is `floor(travel / (πD) × CPR)`; [`Chassis::quadrature`] gives the
//!   A/B levels of that count.
//! - **Slip and noise** (off by default, seeded, deterministic): with
//!   [`ChassisConfig::encoder_slip`] an encoder wheel loses a random fraction in
//!   `[0, slip)` of each sub-step's travel (it under-reads, as a wheel skidding on the table
//!   does, and the odometry drifts from the ground truth); with
//!   [`ChassisConfig::encoder_noise_counts`] every reading after a [`Chassis::step`] is off by
//!   a random `−n..=n` counts that do not accumulate (edge jitter). The propulsion wheels never
//!   slip.
//! - **Walls**: the robot's footprint is a circle of `robot_radius_mm` around the axle centre;
//!   the table's borders (`table_x_mm × table_y_mm`, 3000 × 2000) are walls. A sub-step that
//!   would move the footprint into a wall is refused: the robot stays, its forward speed drops
//!   to 0 (inelastic contact: the wheels cannot slide sideways), the motors stall; turning on
//!   the spot is still possible. [`Chassis::wall_contact`] says since when it is pressed.
//! - Ground truth is in millimetres and radians, table coordinates (origin at a corner, x along
//!   the 3000 mm side, heading counter-clockwise from +x).

use core::f64::consts::PI;

use nalgebra::{Matrix2, Vector2};

pub mod svg;

/// One DC motor with its gearbox, and the friction of its wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorParams {
    /// Armature resistance (Ω).
    pub resistance_ohm: f64,
    /// Armature inductance (H).
    pub inductance_h: f64,
    /// Torque constant (N·m/A); the back-EMF constant (V·s/rad) is the same in SI.
    pub kt_nm_per_a: f64,
    /// Rotor inertia (kg·m²).
    pub rotor_inertia_kg_m2: f64,
    /// Gear ratio (motor turns per wheel turn).
    pub gear_ratio: f64,
    /// Coulomb friction at the wheel (N·m).
    pub coulomb_friction_nm: f64,
    /// Viscous friction at the wheel (N·m per rad/s).
    pub viscous_friction_nm_s: f64,
}

impl Default for MotorParams {
    /// A 12 V gear motor: 2 Ω, 1 mH, 0.02 N·m/A, 1:20 gear.
    fn default() -> Self {
        MotorParams {
            resistance_ohm: 2.0,
            inductance_h: 1e-3,
            kt_nm_per_a: 0.02,
            rotor_inertia_kg_m2: 1.5e-6,
            gear_ratio: 20.0,
            coulomb_friction_nm: 0.03,
            viscous_friction_nm_s: 1e-4,
        }
    }
}

/// The robot's geometry and the environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisConfig {
    /// Both motors.
    pub motor: MotorParams,
    /// Battery voltage (V): full duty applies it.
    pub battery_v: f64,
    /// Robot mass (kg).
    pub mass_kg: f64,
    /// Robot moment of inertia about its axle centre (kg·m²).
    pub inertia_kg_m2: f64,
    /// Propulsion wheel diameter (mm).
    pub drive_wheel_diameter_mm: f64,
    /// Distance between the propulsion wheels (mm).
    pub drive_track_mm: f64,
    /// Encoder counts per encoder-wheel revolution (quadrature edges).
    pub encoder_counts_per_rev: u32,
    /// Encoder wheel diameter (mm).
    pub encoder_wheel_diameter_mm: f64,
    /// Distance between the encoder wheels (mm).
    pub encoder_track_mm: f64,
    /// Footprint radius around the axle centre (mm), for the walls.
    pub robot_radius_mm: f64,
    /// Table length (mm, along x).
    pub table_x_mm: f64,
    /// Table width (mm, along y).
    pub table_y_mm: f64,
    /// Integration sub-step (µs, at least 1).
    pub substep_us: u32,
    /// Encoder wheel slip: each sub-step loses a random fraction in `[0, slip)` of its travel
    /// (0 = off).
    pub encoder_slip: f64,
    /// Encoder reading noise: ± this many counts, re-drawn at every step (0 = off).
    pub encoder_noise_counts: u32,
    /// Seed of the slip and noise draws.
    pub seed: u64,
}

impl Default for ChassisConfig {
    /// 6 kg, 72 mm propulsion wheels 230 mm apart, the encoder wheels (14 400
    /// counts/rev, 55 mm, 290 mm apart), 12 V battery (1.08 m/s no-load), a 150 mm footprint,
    /// the 3000 × 2000 mm table, no slip, no noise.
    fn default() -> Self {
        ChassisConfig {
            motor: MotorParams::default(),
            battery_v: 12.0,
            mass_kg: 6.0,
            inertia_kg_m2: 0.08,
            drive_wheel_diameter_mm: 72.0,
            drive_track_mm: 230.0,
            encoder_counts_per_rev: 14_400,
            encoder_wheel_diameter_mm: 55.0,
            encoder_track_mm: 290.0,
            robot_radius_mm: 150.0,
            table_x_mm: 3000.0,
            table_y_mm: 2000.0,
            substep_us: 50,
            encoder_slip: 0.0,
            encoder_noise_counts: 0,
            seed: 0,
        }
    }
}

/// A table border.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wall {
    /// x = 0.
    West,
    /// x = table length.
    East,
    /// y = 0.
    South,
    /// y = table width.
    North,
}

/// The robot pressed against a wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WallContact {
    /// Which border.
    pub wall: Wall,
    /// Time of the first refused sub-step of this contact (µs, the caller's clock).
    pub since_us: u64,
}

/// Ground-truth pose (mm, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundPose {
    /// x (mm).
    pub x_mm: f64,
    /// y (mm).
    pub y_mm: f64,
    /// Heading (rad, not wrapped).
    pub theta_rad: f64,
}

/// The chassis. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct Chassis {
    cfg: ChassisConfig,
    /// Wheel Jacobian: wheel angular speeds = `jac · [v, ω]`.
    jac: Matrix2<f64>,
    /// Inverse mass matrix.
    m_inv: Matrix2<f64>,
    duty: Vector2<f64>,
    current: Vector2<f64>,
    /// `[v (m/s), ω (rad/s)]`.
    vel: Vector2<f64>,
    /// Pose in metres and radians.
    x: f64,
    y: f64,
    theta: f64,
    /// Encoder wheel travel (mm): left, right.
    enc_travel: [f64; 2],
    enc_noise: [i64; 2],
    push_n: f64,
    rng: crate::rng::SplitMix64,
    last_us: Option<u64>,
    contact: Option<WallContact>,
}

impl Chassis {
    /// A robot at rest at `pose`, motors off.
    pub fn new(cfg: ChassisConfig, pose: GroundPose) -> Self {
        let r = cfg.drive_wheel_diameter_mm / 2000.0;
        let b = cfg.drive_track_mm / 1000.0;
        let jac = Matrix2::new(1.0 / r, -b / (2.0 * r), 1.0 / r, b / (2.0 * r));
        let reflected = cfg.motor.gear_ratio * cfg.motor.gear_ratio * cfg.motor.rotor_inertia_kg_m2;
        // Kinetic energy ½mv² + ½Jω² + Σ½J_w ω_i², ω_i = (v ∓ ωb/2)/r: diagonal mass matrix.
        let m = Matrix2::new(
            cfg.mass_kg + 2.0 * reflected / (r * r),
            0.0,
            0.0,
            cfg.inertia_kg_m2 + reflected * b * b / (2.0 * r * r),
        );
        let m_inv = m.try_inverse().unwrap_or_else(Matrix2::identity);
        Chassis {
            cfg,
            jac,
            m_inv,
            duty: Vector2::zeros(),
            current: Vector2::zeros(),
            vel: Vector2::zeros(),
            x: pose.x_mm / 1000.0,
            y: pose.y_mm / 1000.0,
            theta: pose.theta_rad,
            enc_travel: [0.0; 2],
            enc_noise: [0; 2],
            push_n: 0.0,
            rng: crate::rng::SplitMix64::new(cfg.seed),
            last_us: None,
            contact: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ChassisConfig {
        &self.cfg
    }

    /// Sets the motor duties (fractions of the battery voltage, clamped to `[-1, 1]`; NaN = 0);
    /// positive drives the robot forward on that side.
    pub fn set_duty(&mut self, left: f64, right: f64) {
        let c = |d: f64| if d.is_nan() { 0.0 } else { d.clamp(-1.0, 1.0) };
        self.duty = Vector2::new(c(left), c(right));
    }

    /// Changes the battery voltage (V).
    pub fn set_battery_voltage(&mut self, volts: f64) {
        self.cfg.battery_v = volts.max(0.0);
    }

    /// An external force along the robot's heading (N; negative pushes it backward), e.g. an
    /// opponent pushing.
    pub fn set_push(&mut self, forward_n: f64) {
        self.push_n = forward_n;
    }

    /// Advances the model to `now_us` (the first call only sets the time origin).
    pub fn step(&mut self, now_us: u64) {
        let Some(last) = self.last_us else {
            self.last_us = Some(now_us);
            return;
        };
        if now_us <= last {
            return;
        }
        let sub = u64::from(self.cfg.substep_us.max(1));
        let mut t = last;
        while t < now_us {
            let h_us = sub.min(now_us - t);
            t += h_us;
            self.substep(h_us as f64 * 1e-6, t);
        }
        self.last_us = Some(now_us);
        let n = i64::from(self.cfg.encoder_noise_counts);
        if n > 0 {
            for e in &mut self.enc_noise {
                *e = self.rng.below(2 * n as u64 + 1) as i64 - n;
            }
        }
    }

    fn substep(&mut self, h: f64, t_end_us: u64) {
        let mp = self.cfg.motor;
        let g = mp.gear_ratio;
        let wheel_w = self.jac * self.vel;
        // Armature current, implicit in R.
        let volts = self.duty * self.cfg.battery_v;
        let l = mp.inductance_h.max(1e-9);
        for i in 0..2 {
            let emf = mp.kt_nm_per_a * g * wheel_w[i];
            self.current[i] =
                (self.current[i] + h / l * (volts[i] - emf)) / (1.0 + h * mp.resistance_ohm / l);
        }
        // Wheel torques: motor through the gear, minus friction (Coulomb smoothed near 0).
        let friction =
            |w: f64| mp.coulomb_friction_nm * (w / 0.05).tanh() + mp.viscous_friction_nm_s * w;
        let tau = Vector2::new(
            g * mp.kt_nm_per_a * self.current[0] - friction(wheel_w[0]),
            g * mp.kt_nm_per_a * self.current[1] - friction(wheel_w[1]),
        );
        let q = self.jac.transpose() * tau + Vector2::new(self.push_n, 0.0);
        self.vel += self.m_inv * q * h;

        let (v, w) = (self.vel[0], self.vel[1]);
        let mid = self.theta + w * h / 2.0;
        let nx = self.x + v * h * mid.cos();
        let ny = self.y + v * h * mid.sin();
        let translate = match self.wall_hit(nx, ny) {
            Some(wall) => {
                self.vel[0] = 0.0;
                if self.contact.map(|c| c.wall) != Some(wall) {
                    self.contact = Some(WallContact {
                        wall,
                        since_us: t_end_us,
                    });
                }
                false
            }
            None => {
                if nx != self.x || ny != self.y {
                    self.contact = None;
                }
                self.x = nx;
                self.y = ny;
                true
            }
        };
        self.theta += w * h;
        let half_e = self.cfg.encoder_track_mm / 2.0;
        let ground = if translate { v * 1000.0 } else { 0.0 };
        let under = [ground - w * half_e, ground + w * half_e];
        for (travel, speed) in self.enc_travel.iter_mut().zip(under) {
            let mut d = speed * h;
            if self.cfg.encoder_slip > 0.0 {
                d *= 1.0 - self.rng.unit() * self.cfg.encoder_slip;
            }
            *travel += d;
        }
    }

    /// The wall the footprint centred at (x, y) m would enter, moving from the current pose.
    fn wall_hit(&self, nx: f64, ny: f64) -> Option<Wall> {
        let r = self.cfg.robot_radius_mm / 1000.0;
        let (tx, ty) = (self.cfg.table_x_mm / 1000.0, self.cfg.table_y_mm / 1000.0);
        if nx - r < 0.0 && nx < self.x {
            Some(Wall::West)
        } else if nx + r > tx && nx > self.x {
            Some(Wall::East)
        } else if ny - r < 0.0 && ny < self.y {
            Some(Wall::South)
        } else if ny + r > ty && ny > self.y {
            Some(Wall::North)
        } else {
            None
        }
    }

    /// Ground-truth pose of the axle centre.
    pub fn pose(&self) -> GroundPose {
        GroundPose {
            x_mm: self.x * 1000.0,
            y_mm: self.y * 1000.0,
            theta_rad: self.theta,
        }
    }

    /// Ground-truth forward speed (mm/s) and angular speed (rad/s).
    pub fn speed(&self) -> (f64, f64) {
        (self.vel[0] * 1000.0, self.vel[1])
    }

    /// Armature currents (A): left, right.
    pub fn currents(&self) -> (f64, f64) {
        (self.current[0], self.current[1])
    }

    /// Encoder counters (left, right), as a 32-bit counter reads them (wrapping).
    pub fn encoder_counts(&self) -> (i32, i32) {
        let per_mm =
            f64::from(self.cfg.encoder_counts_per_rev) / (PI * self.cfg.encoder_wheel_diameter_mm);
        let c =
            |i: usize| ((self.enc_travel[i] * per_mm).floor() as i64 + self.enc_noise[i]) as i32;
        (c(0), c(1))
    }

    /// Quadrature A/B levels of an encoder (`0` = left, `1` = right) for its current count:
    /// counting up is the sequence (0,0) → (1,0) → (1,1) → (0,1).
    pub fn quadrature(&self, encoder: usize) -> (bool, bool) {
        let (l, r) = self.encoder_counts();
        let count = if encoder == 0 { l } else { r };
        match count.rem_euclid(4) {
            0 => (false, false),
            1 => (true, false),
            2 => (true, true),
            _ => (false, true),
        }
    }

    /// The wall the robot is pressed against, and since when.
    pub fn wall_contact(&self) -> Option<WallContact> {
        self.contact
    }
}
