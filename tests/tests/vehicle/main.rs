//! vehicle-sim over loopback UDP, one module per protocol concern. Each test runs its own
//! vehicle in this process on an OS-chosen port and talks to it through the shared fixture in
//! `tests/src` (every await under a timeout). One test binary, so the modules link once.

mod bad_input;
mod commands;
mod disturbances;
mod failures;
mod gps_battery;
mod identity;
mod lockstep;
mod logs;
mod mission;
mod params;
mod setpoints;
mod streams;
