//! The real lab on the other side of the wires (issue 13): motion capture in over VRPN
//! ([`vrpn_client`]), the drive link out (to come). Everything here runs off the flight loop's
//! thread and meets it only through lock-free queues.

pub mod vrpn_client;
