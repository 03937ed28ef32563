//! The real lab on the other side of the wires (issue 13): motion capture in over VRPN
//! ([`vrpn_client`]), the drive link out, and the vehicle behind the seam that joins them
//! ([`vehicle`]). The client runs off the flight loop's thread and meets it only through a
//! lock-free queue; the vehicle's drive send is non-blocking.

pub mod config;
pub mod vehicle;
pub mod vrpn_client;
