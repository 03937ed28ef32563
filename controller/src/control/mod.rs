//! The control laws of the reference paper (SPEC §2, §3): the position law of eq. 4 with the
//! model-reference adaptive term of eqs. 8–13, the quaternion attitude law and the inverse
//! actuator map (mixer).

pub mod attitude;
pub mod mixer;
pub mod mrac;
pub mod position;
pub mod rbf;
