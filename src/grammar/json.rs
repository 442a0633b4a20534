//! The grammar JSON (`tilekit simplify -o grammar.json`, docs/formats.md): the
//! tile graph it was computed from, the global cuts, and the simplified
//! decomposition with its report — everything the blocks stage needs.

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::Grammar;
use crate::cuts::GlobalCuts;
use crate::tiles::TileGraph;
use crate::tiles::json::{TileGraphError, TileGraphFile};

pub const FORMAT: &str = "tilekit-grammar";
pub const VERSION: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrammarFile {
    pub format: String,
    pub version: u32,
    pub tile_graph: TileGraphFile,
    pub cuts: GlobalCuts,
    pub grammar: Grammar,
}

#[derive(Debug, Error)]
pub enum GrammarFileError {
    #[error("cannot read {path}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}")]
    Write {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a grammar file: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: the embedded tile graph is invalid")]
    Graph {
        path: String,
        #[source]
        source: TileGraphError,
    },
}

pub fn to_json_string(graph: &TileGraph, cuts: &GlobalCuts, grammar: &Grammar) -> String {
    let file = GrammarFile {
        format: FORMAT.to_owned(),
        version: VERSION,
        tile_graph: TileGraphFile::from_graph(graph),
        cuts: cuts.clone(),
        grammar: grammar.clone(),
    };
    let mut text = serde_json::to_string_pretty(&file).expect("grammar serializes");
    text.push('\n');
    text
}

pub fn write_grammar(
    path: &Path,
    graph: &TileGraph,
    cuts: &GlobalCuts,
    grammar: &Grammar,
) -> Result<(), GrammarFileError> {
    crate::files::write_atomically(path, to_json_string(graph, cuts, grammar).as_bytes()).map_err(
        |source| GrammarFileError::Write {
            path: path.display().to_string(),
            source,
        },
    )
}

pub fn read_grammar(path: &Path) -> Result<(TileGraph, GlobalCuts, Grammar), GrammarFileError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| GrammarFileError::Read {
        path: name.clone(),
        source,
    })?;
    let file: GrammarFile = serde_json::from_str(&text).map_err(|e| GrammarFileError::Parse {
        path: name.clone(),
        message: e.to_string(),
    })?;
    if file.format != FORMAT || file.version != VERSION {
        return Err(GrammarFileError::Parse {
            path: name,
            message: format!(
                "format \"{}\" version {}, expected \"{FORMAT}\" version {VERSION}",
                file.format, file.version
            ),
        });
    }
    let graph = file
        .tile_graph
        .into_graph()
        .map_err(|source| GrammarFileError::Graph { path: name, source })?;
    Ok((graph, file.cuts, file.grammar))
}
