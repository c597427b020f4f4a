//! The policies an evaluation runs: the open-loop trot or a policy file, and where to find them.

use crate::error::EvalError;
use rat_core::engine::EngineId;
use rat_core::policy::Policy;
use rat_core::spec::EnvSpec;
use rat_policies::OpenLoopTrot;
use rat_policies::checkpoint::PolicyFile;
use std::path::{Path, PathBuf};

/// A policy under evaluation: the open-loop trot (`a = 1`) or a trained policy file.
#[derive(Debug, Clone)]
pub struct PolicySource {
    /// Label in tables and file names: `trot`, the file's path ([`load`](Self::load)) or its run
    /// ([`run_label`](Self::run_label), as the transfer report names policies).
    pub label: String,
    /// The policy file (`None` for the trot).
    pub file: Option<PolicyFile>,
    /// Where the file was loaded from.
    pub path: Option<PathBuf>,
}

impl PolicySource {
    /// The open-loop trot (`a = 1`).
    pub fn trot() -> Self {
        PolicySource {
            label: "trot".into(),
            file: None,
            path: None,
        }
    }

    /// A policy file, labelled with its path.
    ///
    /// # Errors
    /// [`EvalError::Checkpoint`] if the file is missing, corrupt or inconsistent.
    pub fn load(path: &Path) -> Result<Self, EvalError> {
        Ok(PolicySource {
            label: path.display().to_string(),
            file: Some(PolicyFile::load(path)?),
            path: Some(path.to_path_buf()),
        })
    }

    /// The label of a trained policy by its run: `ppo-<engine>-<terrain>-s<seed>`, with `-dr` when
    /// it was trained under domain randomisation; `trot` for the trot.
    pub fn run_label(&self) -> String {
        match &self.file {
            None => "trot".into(),
            Some(f) => format!(
                "ppo-{}-{}-s{}{}",
                f.trained.backend,
                f.trained.terrain,
                f.trained.seed,
                if f.trained.config.randomization.is_identity() {
                    ""
                } else {
                    "-dr"
                }
            ),
        }
    }

    /// The same policy labelled by its run ([`run_label`](Self::run_label)).
    pub fn with_run_label(mut self) -> Self {
        self.label = self.run_label();
        self
    }

    /// The engine the policy was trained on (`None` for the trot).
    pub fn source_engine(&self) -> Option<EngineId> {
        self.file
            .as_ref()
            .map(|f| EngineId::from_name(&f.trained.backend))
    }

    /// The terrain the policy was trained on (`None` for the trot).
    pub fn train_terrain(&self) -> Option<&str> {
        self.file.as_ref().map(|f| f.trained.terrain.as_str())
    }

    /// RL steps of training behind the policy (`None` for the trot).
    pub fn trained_rl_steps(&self) -> Option<u64> {
        self.file.as_ref().map(|f| f.trained.rl_steps)
    }

    /// A fresh instance of the policy (deterministic, mean actions, for trained ones).
    pub fn instantiate(&self) -> Box<dyn Policy> {
        match &self.file {
            Some(f) => Box::new(f.to_policy()),
            None => Box::new(OpenLoopTrot::default()),
        }
    }

    /// The env spec the policy acts in: a policy file's own, or `trot_env` for the trot.
    pub fn env_spec(&self, trot_env: &EnvSpec) -> EnvSpec {
        self.file
            .as_ref()
            .map(|f| f.env_spec.clone())
            .unwrap_or_else(|| trot_env.clone())
    }
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> EvalError + '_ {
    move |source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Expands policy arguments: `trot`, a policy file, or a training directory, which stands for its
/// `policy.json` and every `snapshots/*.json`, sorted by training RL steps (the final policy left
/// out where it repeats the last snapshot). Labels are the files' paths.
///
/// # Errors
/// [`EvalError::UnknownPolicy`] for a path that does not exist, [`EvalError::EmptyRunDirectory`]
/// for a directory without policies, [`EvalError::Io`] for an unreadable directory,
/// [`EvalError::Checkpoint`] for a bad policy file.
pub fn expand_policies(args: &[String]) -> Result<Vec<PolicySource>, EvalError> {
    let mut out = vec![];
    for a in args {
        let p = Path::new(a);
        if a == "trot" {
            out.push(PolicySource::trot());
        } else if p.is_file() {
            out.push(PolicySource::load(p)?);
        } else if p.is_dir() {
            let mut files: Vec<PathBuf> = vec![];
            let snaps = p.join("snapshots");
            if snaps.is_dir() {
                for e in std::fs::read_dir(&snaps).map_err(io_error(&snaps))? {
                    let f = e.map_err(io_error(&snaps))?.path();
                    if f.extension().is_some_and(|x| x == "json") {
                        files.push(f);
                    }
                }
            }
            if p.join("policy.json").is_file() {
                files.push(p.join("policy.json"));
            }
            let mut loaded = files
                .iter()
                .map(|f| PolicySource::load(f))
                .collect::<Result<Vec<_>, _>>()?;
            loaded.sort_by_key(|e| (e.trained_rl_steps(), e.label.clone()));
            // The final policy.json duplicates the last snapshot when the run ended on one.
            loaded.dedup_by(|b, a| {
                a.trained_rl_steps() == b.trained_rl_steps()
                    && a.file.as_ref().map(|f| &f.policy.params)
                        == b.file.as_ref().map(|f| &f.policy.params)
            });
            if loaded.is_empty() {
                return Err(EvalError::EmptyRunDirectory {
                    dir: p.to_path_buf(),
                });
            }
            out.extend(loaded);
        } else {
            return Err(EvalError::UnknownPolicy { name: a.clone() });
        }
    }
    Ok(out)
}

/// Every policy file under `dir` (`dir/*.json` and `dir/*/policy.json`), sorted by path and
/// labelled by run ([`PolicySource::run_label`]), as the transfer report lists them.
///
/// # Errors
/// [`EvalError::Io`] if `dir` cannot be read, [`EvalError::Checkpoint`] for a bad policy file.
pub fn discover_policies(dir: &Path) -> Result<Vec<PolicySource>, EvalError> {
    let mut paths = vec![];
    for entry in std::fs::read_dir(dir).map_err(io_error(dir))? {
        let p = entry.map_err(io_error(dir))?.path();
        if p.is_dir() {
            let f = p.join("policy.json");
            if f.is_file() {
                paths.push(f);
            }
        } else if p.extension().is_some_and(|e| e == "json") {
            paths.push(p);
        }
    }
    paths.sort();
    paths
        .iter()
        .map(|p| PolicySource::load(p).map(PolicySource::with_run_label))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../models/policies")
            .join(name)
            .join("policy.json")
    }

    #[test]
    fn labels_and_provenance() {
        let t = PolicySource::trot();
        assert_eq!((t.label.as_str(), t.run_label().as_str()), ("trot", "trot"));
        assert_eq!(t.source_engine(), None);
        let p = PolicySource::load(&shipped("rapier-flat")).unwrap();
        assert!(p.label.ends_with("rapier-flat/policy.json"), "{}", p.label);
        assert_eq!(p.source_engine(), Some(EngineId::Rapier));
        assert_eq!(p.train_terrain(), Some("flat"));
        assert!(
            p.clone()
                .with_run_label()
                .label
                .starts_with("ppo-rapier-flat-s")
        );
        assert_eq!(
            p.env_spec(&EnvSpec::shipped()).action_space.name(),
            "hierarchical"
        );
    }

    #[test]
    fn bad_arguments_are_typed_errors() {
        assert!(matches!(
            expand_policies(&["no/such/file.json".into()]),
            Err(EvalError::UnknownPolicy { .. })
        ));
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            expand_policies(&[dir.path().display().to_string()]),
            Err(EvalError::EmptyRunDirectory { .. })
        ));
        assert!(matches!(
            discover_policies(&dir.path().join("missing")),
            Err(EvalError::Io { .. })
        ));
    }
}
