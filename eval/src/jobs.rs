//! The parallel job runner every evaluation and report uses.
//!
//! [`run`] hands a list of jobs to worker threads and returns their results in the order of the
//! list, whatever thread ran which job and in what order, so a report is the same with 1 or 8
//! threads. Each worker keeps its own state, a [`Worker`]:
//!
//! - an engine compiles a scene once per run and engine, shared by every worker ([`Engines`]:
//!   MuJoCo's `mjModel` is built once, not per episode);
//! - a worker keeps one env (one backend) per engine and scene it has met and resets it between
//!   episodes instead of building a backend per episode. A reset returns a backend to the state of
//!   a fresh one (the conformance kit's determinism check, and this module's tests on every
//!   engine compiled in), so results do not depend on which episodes a worker ran before.
//!
//! A failing job stops the run: the workers take no new job, and [`run`] returns the error of the
//! first failing job in list order among those that ran. A panicking job is caught and reported as
//! [`EvalError::JobPanicked`].
//!
//! PyBullet holds the GIL in this process: to keep several cores busy on it, give the runner a
//! registry whose PyBullet engine runs worker processes
//! ([`registry::builtin_for_threads`](crate::registry::builtin_for_threads)).

use crate::error::EvalError;
use rat_core::engine::{DynBackend, DynCompiled, EngineId, Registry};
use rat_core::env::Env;
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

type CompileSlot = Arc<OnceLock<Result<Arc<dyn DynCompiled>, BackendError>>>;

/// The engines of a run and the scenes they compiled, shared by the workers: each (engine, scene)
/// pair compiles once, on the first worker that asks for it, while the others wait for that
/// compilation (different pairs compile in parallel).
pub struct Engines<'r> {
    registry: &'r Registry,
    compiled: Mutex<Vec<(EngineId, CompiledScene, CompileSlot)>>,
}

impl<'r> Engines<'r> {
    /// No scene compiled yet.
    pub fn new(registry: &'r Registry) -> Engines<'r> {
        Engines {
            registry,
            compiled: Mutex::new(Vec::new()),
        }
    }

    /// The registry the engines come from.
    pub fn registry(&self) -> &'r Registry {
        self.registry
    }

    /// `scene` compiled by the engine `id` (compiled on the first call, shared afterwards).
    ///
    /// # Errors
    /// [`EvalError::Registry`] for an engine the registry does not have, or the engine's
    /// [`BackendError`] (every caller of the pair gets the same error).
    pub fn compiled(
        &self,
        id: EngineId,
        scene: &CompiledScene,
    ) -> Result<Arc<dyn DynCompiled>, EvalError> {
        let engine = self.registry.get(id)?;
        let slot = {
            let mut list = self.compiled.lock().unwrap_or_else(|p| p.into_inner());
            match list.iter().find(|(i, s, _)| *i == id && s == scene) {
                Some((_, _, slot)) => slot.clone(),
                None => {
                    let slot = CompileSlot::default();
                    list.push((id, scene.clone(), slot.clone()));
                    slot
                }
            }
        };
        slot.get_or_init(|| engine.compile(scene))
            .clone()
            .map_err(EvalError::Backend)
    }
}

/// A worker thread's state: the envs it keeps, one per engine and scene.
pub struct Worker<'a, 'r> {
    engines: &'a Engines<'r>,
    envs: Vec<(EngineId, CompiledScene, Env<DynBackend>)>,
}

impl<'a, 'r> Worker<'a, 'r> {
    /// A worker without envs, drawing on `engines`.
    pub fn new(engines: &'a Engines<'r>) -> Worker<'a, 'r> {
        Worker {
            engines,
            envs: Vec::new(),
        }
    }

    /// The shared engines.
    pub fn engines(&self) -> &'a Engines<'r> {
        self.engines
    }

    /// This worker's env of `scene` on the engine `id`: built on first use, then the same env (its
    /// backend reset by every [`Env::reset`]). Tracing is off on a new env and stays as the last
    /// job left it.
    ///
    /// # Errors
    /// As [`Engines::compiled`]; [`EvalError::Backend`] if the engine cannot make a simulation.
    pub fn env(
        &mut self,
        id: EngineId,
        scene: &CompiledScene,
    ) -> Result<&mut Env<DynBackend>, EvalError> {
        let k = match self
            .envs
            .iter()
            .position(|(i, s, _)| *i == id && s == scene)
        {
            Some(k) => k,
            None => {
                let env = self.engines.compiled(id, scene)?.env()?;
                self.envs.push((id, scene.clone(), env));
                self.envs.len() - 1
            }
        };
        Ok(&mut self.envs[k].2)
    }

    /// How many envs this worker keeps.
    pub fn env_count(&self) -> usize {
        self.envs.len()
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Runs `work` on every job with up to `threads` worker threads (at least 1, at most one per
/// job) and returns the results in the order of `jobs`. `work` gets the worker's state, the job's
/// index in `jobs` and the job.
///
/// # Errors
/// The error of the first failing job in list order among those that ran (see the module docs);
/// [`EvalError::JobPanicked`] for a job that panicked.
pub fn run<J, R, F>(
    engines: &Engines<'_>,
    threads: usize,
    jobs: &[J],
    work: F,
) -> Result<Vec<R>, EvalError>
where
    J: Sync,
    R: Send,
    F: Fn(&mut Worker<'_, '_>, usize, &J) -> Result<R, EvalError> + Sync,
{
    let slots: Vec<Mutex<Option<Result<R, EvalError>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let worker_loop = || {
        let mut worker = Worker::new(engines);
        while !failed.load(Ordering::Acquire) {
            let i = next.fetch_add(1, Ordering::AcqRel);
            let Some(job) = jobs.get(i) else { break };
            let r = std::panic::catch_unwind(AssertUnwindSafe(|| work(&mut worker, i, job)))
                .unwrap_or_else(|p| {
                    Err(EvalError::JobPanicked {
                        job: i,
                        message: panic_message(p.as_ref()),
                    })
                });
            let stop = r.is_err();
            *slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
            if stop {
                failed.store(true, Ordering::Release);
                break;
            }
        }
    };
    let n = threads.clamp(1, jobs.len().max(1));
    if n == 1 {
        worker_loop();
    } else {
        std::thread::scope(|s| {
            for _ in 0..n {
                s.spawn(worker_loop);
            }
        });
    }
    let mut out = Vec::with_capacity(jobs.len());
    let mut first_error = None;
    for slot in slots {
        match slot.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some(Ok(r)) => out.push(r),
            Some(Err(e)) => {
                first_error.get_or_insert(e);
            }
            None => {}
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::builtin;
    use rat_core::rollout::rollout;
    use rat_policies::OpenLoopTrot;

    #[test]
    fn results_come_in_job_order_and_errors_are_the_first_in_that_order() {
        let registry = Registry::empty();
        let engines = Engines::new(&registry);
        let jobs: Vec<u64> = (0..50).collect();
        for threads in [1, 2, 7] {
            let out = run(&engines, threads, &jobs, |_, i, j| {
                assert_eq!(i as u64, *j);
                std::thread::yield_now();
                Ok(j * j)
            })
            .unwrap();
            assert_eq!(out, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
        }
        let e = run(&engines, 1, &jobs, |_, _, j| {
            if *j >= 3 {
                Err(EvalError::UnknownPolicy {
                    name: j.to_string(),
                })
            } else {
                Ok(*j)
            }
        })
        .unwrap_err();
        assert!(matches!(e, EvalError::UnknownPolicy { name } if name == "3"));
        let e = run(&engines, 2, &jobs, |_, _, j| {
            if *j == 10 {
                panic!("job ten");
            }
            Ok(*j)
        })
        .unwrap_err();
        assert!(
            matches!(&e, EvalError::JobPanicked { job: 10, message } if message == "job ten"),
            "{e}"
        );
        assert!(
            run(&engines, 3, &[] as &[u8], |_, _, _| Ok(()))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn an_unknown_engine_is_a_registry_error() {
        let registry = Registry::empty();
        let engines = Engines::new(&registry);
        let scene = CompiledScene::shipped("flat").unwrap();
        assert!(matches!(
            engines.compiled(EngineId::Rapier, &scene),
            Err(EvalError::Registry(_))
        ));
    }

    /// What the runner relies on: an episode on a worker's env that ran other episodes (other
    /// seeds, another scene on the same worker) is bit-identical to the episode on a fresh
    /// backend, on every engine of this build.
    #[test]
    fn a_reset_backend_runs_like_a_fresh_one_on_every_engine() {
        let registry = builtin();
        let mut spec = rat_core::spec::EnvSpec::shipped();
        spec.episode.max_rl_steps = 12;
        spec.episode.init_noise = rat_core::spec::InitNoiseSpec::evaluation();
        let planks =
            CompiledScene::new(rat_core::spec::Scene::shipped("planks").unwrap(), spec).unwrap();
        let flat = planks
            .with_terrain(rat_core::spec::TerrainSpec::named("flat").unwrap())
            .unwrap();
        for id in registry.available() {
            let engines = Engines::new(&registry);
            let fresh = |seed| {
                let mut env = engines.compiled(id, &planks).unwrap().env().unwrap();
                rollout(&mut env, &mut OpenLoopTrot::default(), seed, None).unwrap()
            };
            let (a3, a5) = (fresh(3), fresh(5));
            let mut w = Worker::new(&engines);
            let mut run_on = |scene: &CompiledScene, seed| {
                let env = w.env(id, scene).unwrap();
                rollout(env, &mut OpenLoopTrot::default(), seed, None).unwrap()
            };
            run_on(&planks, 0);
            run_on(&flat, 1);
            let b3 = run_on(&planks, 3);
            let b5 = run_on(&planks, 5);
            assert_eq!(a3, b3, "{id}: seed 3 after other episodes");
            assert_eq!(a5, b5, "{id}: seed 5 after other episodes");
            assert_ne!(a3.trajectory, a5.trajectory, "{id}: seeds differ");
            assert_eq!(w.env_count(), 2);
        }
    }
}
