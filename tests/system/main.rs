//! The system tests, one test binary: the `synergait` binary end to end (CLI, the emulated servo
//! chain, `synergait run`) and the control loop closed in MuJoCo. One module per topic; the
//! helpers are in `tests/src/lib.rs`.

// Counts allocations per thread, so an allocation test sees only its own thread's allocations.
#[global_allocator]
static GLOBAL: synergait_system_tests::Counting = synergait_system_tests::Counting;

mod calibrate;
mod cli_bus;
mod cli_consistency;
mod cli_synergy;
mod control_alloc;
mod control_run;
mod control_sim;
mod control_watch;
mod cpg_cli;
mod cpg_observe;
mod fault_isolation;
mod faults;
mod inputs;
mod lean_trim;
mod logs;
mod navigation;
mod odometry;
mod omni;
mod pattern;
mod plots;
mod push_recovery;
mod retarget;
mod scenes;
mod servo_model;
mod sim_coupling;
mod sim_plot;
mod sim_sweep;
mod sim_view;
mod sim_walk_metrics;
mod status_line;
mod sway_watch;
mod tune;
mod twin;
mod walk;
