//! The command-line flags that choose what the soles stand on, shared by `wbc-plant` and
//! the `wbc` tools that step a plant in-process, so every program spells them the same.

use crate::config::{Ground, PlantConfig};
use crate::floor::FloorConfig;
use crate::support::SoleRect;
use clap::{Args, ValueEnum};
use controller::rt::input;

/// What the soles stand on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Supports {
    /// A rigid floor: unilateral contact with Coulomb friction at the sole corners; feet
    /// lift, tip and slide, and the robot can fall.
    Floor,
    /// Each sole bolted where it starts by a rigid bilateral constraint (the ground can
    /// pull): the model the control law assumes, for testing the law in its own terms.
    Anchored,
}

/// Ground flags (`#[command(flatten)]` them into a program's arguments).
#[derive(Debug, Clone, Args)]
pub struct GroundArgs {
    /// What the soles stand on (a fixed-base robot has no soles and ignores this).
    #[arg(long, value_enum, default_value_t = Supports::Floor)]
    pub supports: Supports,
    /// Floor: height of the floor plane (world z, m). The robot starts standing on it.
    #[arg(long, default_value_t = 0.0, value_name = "M",
          value_parser = input::f64_in(-1e3, 1e3))]
    pub floor_height: f64,
    /// Coulomb friction coefficient μ between sole and floor (anchored: of the friction
    /// check), 0..=10.
    #[arg(long, default_value_t = 0.7, value_name = "MU",
          value_parser = input::f64_in(0.0, 10.0), allow_negative_numbers = true)]
    pub mu: f64,
    /// Floor: compliant friction: a sticking sole corner slides at this speed per newton of
    /// friction force (m/s/N; 0: rigid sticking). Soft contacts and rubber soles creep so;
    /// 1e-3 is roughly MuJoCo's default soft friction at the built-in humanoid's corners.
    #[arg(long, default_value_t = 0.0, value_name = "M_PER_S_PER_N",
          value_parser = input::f64_in(0.0, 1.0))]
    pub floor_creep: f64,
    /// A sole: the URDF frame at its centre, and its rectangle in that frame
    /// (X0,X1,Y0,Y1 m, X0 < X1, Y0 < Y1) for URDFs without the corner frames
    /// `<FRAME>_fl/_fr/_bl/_br`. Repeat per sole; given, these are the robot's soles
    /// (default: `l_sole` and `r_sole` on a floating base).
    #[arg(long, value_name = "FRAME[:X0,X1,Y0,Y1]", value_parser = parse_sole,
          allow_negative_numbers = true)]
    pub sole: Vec<(String, Option<SoleRect>)>,
    /// Floor: the robot has fallen when its base origin is less than this above the floor
    /// (m; default half its starting height).
    #[arg(long, value_name = "M", value_parser = input::f64_in(0.0, 1e3))]
    pub fall_height: Option<f64>,
    /// Floor: the robot has fallen when a sole tips past this angle from the floor (rad).
    #[arg(long, default_value_t = 0.5, value_name = "RAD",
          value_parser = input::f64_in(0.0, std::f64::consts::PI))]
    pub fall_tilt: f64,
}

impl Default for GroundArgs {
    fn default() -> Self {
        Self {
            supports: Supports::Floor,
            floor_height: 0.0,
            mu: 0.7,
            floor_creep: 0.0,
            sole: Vec::new(),
            fall_height: None,
            fall_tilt: 0.5,
        }
    }
}

impl GroundArgs {
    /// `config` with these flags' ground, friction and soles.
    pub fn apply(&self, config: PlantConfig) -> PlantConfig {
        let ground = match self.supports {
            Supports::Anchored => Ground::Anchored,
            Supports::Floor => {
                let mut floor = FloorConfig {
                    height: self.floor_height,
                    creep: self.floor_creep,
                    ..FloorConfig::default()
                };
                floor.fall.base_height = self.fall_height;
                floor.fall.sole_tilt = self.fall_tilt;
                Ground::Floor(floor)
            }
        };
        let supports =
            (!self.sole.is_empty()).then(|| self.sole.iter().map(|(f, _)| f.clone()).collect());
        let sole_rects = self
            .sole
            .iter()
            .filter_map(|(f, r)| r.map(|r| (f.clone(), r)))
            .collect();
        PlantConfig {
            ground,
            friction_coefficient: self.mu,
            supports,
            sole_rects,
            ..config
        }
    }
}

/// `FRAME[:X0,X1,Y0,Y1]` → the frame name and its rectangle if given.
fn parse_sole(s: &str) -> Result<(String, Option<SoleRect>), String> {
    let usage = "expected FRAME or FRAME:X0,X1,Y0,Y1 (metres, X0 < X1, Y0 < Y1)";
    let Some((frame, nums)) = s.split_once(':') else {
        return match s.trim() {
            "" => Err(usage.to_string()),
            f => Ok((f.to_string(), None)),
        };
    };
    let v: Vec<f64> = nums
        .split(',')
        .map(|n| n.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{nums}' are not four numbers: {usage}"))?;
    match v[..] {
        [x0, x1, y0, y1]
            if !frame.trim().is_empty()
                && v.iter().all(|x| x.is_finite())
                && x0 < x1
                && y0 < y1 =>
        {
            let rect = SoleRect {
                x: [x0, x1],
                y: [y0, y1],
            };
            Ok((frame.trim().to_string(), Some(rect)))
        }
        _ => Err(usage.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sole_parses_and_a_bad_one_says_why() {
        let (f, r) = parse_sole("l_sole:-0.05,0.1,-0.04,0.04").unwrap();
        assert_eq!(f, "l_sole");
        assert_eq!(
            r,
            Some(SoleRect {
                x: [-0.05, 0.1],
                y: [-0.04, 0.04]
            })
        );
        assert_eq!(
            parse_sole("left_sole_link").unwrap(),
            ("left_sole_link".into(), None)
        );
        for bad in [
            "",
            ":0,1,0,1",
            "l:0,1,0",
            "l:1,0,0,1",
            "l:0,1,0,nan",
            "l:a,b,c,d",
        ] {
            assert!(parse_sole(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn the_creep_flag_reaches_the_floor() {
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            ground: GroundArgs,
        }
        let creep = |args: &[&str]| {
            let cli = <Cli as clap::Parser>::try_parse_from([&["plant"], args].concat())?;
            Ok::<_, clap::Error>(match cli.ground.apply(PlantConfig::default()).ground {
                Ground::Floor(f) => f.creep,
                Ground::Anchored => f64::NAN,
            })
        };
        assert_eq!(creep(&[]).unwrap(), 0.0);
        assert_eq!(GroundArgs::default().floor_creep, 0.0);
        assert_eq!(creep(&["--floor-creep", "1e-3"]).unwrap(), 1e-3);
        for bad in ["-1e-3", "2", "nan", "x"] {
            assert!(creep(&["--floor-creep", bad]).is_err(), "{bad} accepted");
        }
    }
}
