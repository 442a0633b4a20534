//! `tilekit fixture NAME -o FILE [parameters]` and `tilekit fixture --list`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

use super::CliError;
use crate::fixtures::{self, FixtureError};
use crate::mesh::{self, Mesh};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, arg_required_else_help = true)]
pub struct FixtureArgs {
    /// Print the fixture names with one-line descriptions.
    #[arg(long)]
    pub list: bool,
    #[command(subcommand)]
    pub fixture: Option<FixtureCommand>,
}

/// Where to write the fixture.
#[derive(Debug, Args)]
pub struct Output {
    /// Output file (.stl, .obj or .3mf).
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Debug, Subcommand)]
pub enum FixtureCommand {
    /// Print the fixture names with one-line descriptions.
    List,
    /// Square posts in a row joined by two rails (paper Fig. 5).
    Fence {
        #[command(flatten)]
        params: fixtures::FenceParams,
        #[command(flatten)]
        out: Output,
    },
    /// Hollow polygonal tower with a merlon ring and a door (Fig. 1).
    Tower {
        #[command(flatten)]
        params: fixtures::TowerParams,
        #[command(flatten)]
        out: Output,
    },
    /// Deck on a wall with a row of round-arched openings (Fig. 13).
    Bridge {
        #[command(flatten)]
        params: fixtures::BridgeParams,
        #[command(flatten)]
        out: Output,
    },
    /// Box building with a grid of recessed windows front and back (Fig. 14).
    House {
        #[command(flatten)]
        params: fixtures::HouseParams,
        #[command(flatten)]
        out: Output,
    },
    /// Four crenellated towers joined by crenellated walls, with a gate (Fig. 15).
    Castle {
        #[command(flatten)]
        params: fixtures::CastleParams,
        #[command(flatten)]
        out: Output,
    },
    /// The house's front wall alone as a slab, all windows identical.
    WindowWall {
        #[command(flatten)]
        params: fixtures::WindowWallParams,
        #[command(flatten)]
        out: Output,
    },
    /// The window wall with one window corner displaced (Fig. 7).
    WindowWallFlawed {
        #[command(flatten)]
        params: fixtures::WindowWallParams,
        #[command(flatten)]
        out: Output,
    },
}

fn print_list() {
    let width = fixtures::NAMES.iter().map(|n| n.len()).max().unwrap_or(0);
    for (name, description) in fixtures::DESCRIPTIONS {
        println!("{name:width$}  {description}");
    }
}

pub fn run(args: FixtureArgs) -> Result<ExitCode, CliError> {
    use FixtureCommand as F;
    let command = match args.fixture {
        None | Some(F::List) => {
            print_list();
            return Ok(ExitCode::SUCCESS);
        }
        Some(command) => command,
    };
    let (name, built, out): (&str, Result<Mesh, FixtureError>, Output) = match command {
        F::List => unreachable!("handled above"),
        F::Fence { params, out } => ("fence", fixtures::fence(&params), out),
        F::Tower { params, out } => ("tower", fixtures::tower(&params), out),
        F::Bridge { params, out } => ("bridge", fixtures::bridge(&params), out),
        F::House { params, out } => ("house", fixtures::house(&params), out),
        F::Castle { params, out } => ("castle", fixtures::castle(&params), out),
        F::WindowWall { params, out } => ("window-wall", fixtures::window_wall(&params), out),
        F::WindowWallFlawed { params, out } => (
            "window-wall-flawed",
            fixtures::window_wall_flawed(&params),
            out,
        ),
    };
    crate::output::check_file(&out.output, &[])?;
    let mesh = built.map_err(|source| CliError::Fixture {
        name: name.to_string(),
        source,
    })?;
    mesh::io::write_file(&out.output, &mesh).map_err(|source| CliError::Write {
        path: out.output.clone(),
        source,
    })?;
    let bbox = mesh
        .bounding_box()
        .ok_or_else(|| CliError::Output(format!("fixture {name} has no triangles")))?;
    println!(
        "wrote {name} to {}: {} triangles, {} vertices, volume {:.3} mm³",
        out.output.display(),
        mesh.triangles.len(),
        mesh.positions.len(),
        mesh.signed_volume()
    );
    println!(
        "bounding box ({:.3}, {:.3}, {:.3}) .. ({:.3}, {:.3}, {:.3}) mm, size {:.3} × {:.3} × {:.3} mm",
        bbox.min.x,
        bbox.min.y,
        bbox.min.z,
        bbox.max.x,
        bbox.max.y,
        bbox.max.z,
        bbox.size().x,
        bbox.size().y,
        bbox.size().z
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::FixtureCommand;
    use crate::cli::{Cli, Command};

    fn parse(args: &[&str]) -> Option<FixtureCommand> {
        match Cli::try_parse_from(args).unwrap().command {
            Command::Fixture(f) => f.fixture,
            _ => panic!("not a fixture command"),
        }
    }

    #[test]
    fn parses_parameters_and_defaults() {
        let args = [
            "tilekit",
            "fixture",
            "house",
            "--columns",
            "5",
            "--floors",
            "2",
            "-o",
            "h.stl",
        ];
        match parse(&args) {
            Some(FixtureCommand::House { params, out }) => {
                assert_eq!(params.windows.columns, 5);
                assert_eq!(params.windows.floors, 2);
                assert_eq!(params.width, crate::fixtures::HouseParams::default().width);
                assert_eq!(out.output.to_str(), Some("h.stl"));
            }
            other => panic!("{other:?}"),
        }
        match parse(&["tilekit", "fixture", "window-wall-flawed", "-o", "w.stl"]) {
            Some(FixtureCommand::WindowWallFlawed { params, .. }) => {
                assert_eq!(params, crate::fixtures::WindowWallParams::default());
            }
            other => panic!("{other:?}"),
        }
        for name in crate::fixtures::NAMES {
            assert!(Cli::try_parse_from(["tilekit", "fixture", name, "-o", "x.stl"]).is_ok());
        }
        assert!(parse(&["tilekit", "fixture", "list"]).is_some());
        assert!(Cli::try_parse_from(["tilekit", "fixture", "--list"]).is_ok());
        assert!(Cli::try_parse_from(["tilekit", "fixture", "house"]).is_err());
    }
}
