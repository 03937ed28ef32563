//! The real lab on the other side of the wires (issue 13): motion capture in over VRPN
//! ([`vrpn_client`]), the drive link out, and the vehicle behind the seam that joins them
//! ([`vehicle`]); their health for the status and the events ([`links`]). The client and the
//! acknowledgement reader run off the flight loop's thread and meet it only through a
//! lock-free queue and atomic counters; the vehicle's drive send is non-blocking.

pub mod config;
pub mod links;
pub mod vehicle;
pub mod vrpn_client;
