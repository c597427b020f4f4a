//! The worker process of `rat_pybullet::PyBulletWorker`: serves the pipe protocol when started as
//! `rat-pybullet-worker __rat-pybullet-worker` (by a `PyBulletWorker`), and explains itself otherwise.

fn main() {
    rat_pybullet::worker::serve_if_requested();
    eprintln!(
        "rat-pybullet-worker: the worker process of rat_pybullet::PyBulletWorker; it is started by the library as `{} {}` and speaks a binary protocol on stdin/stdout",
        rat_pybullet::worker::WORKER_BIN,
        rat_pybullet::worker::WORKER_ARG
    );
    std::process::exit(2);
}
