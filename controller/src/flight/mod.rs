//! The flight step (DESIGN §3): estimators → trajectory → position law → attitude law → mixer,
//! with the supervisor's flight states and failsafes, and its validated configuration.

pub mod config;
pub mod prearm;
pub mod sample;
pub mod seam;
pub mod step;
pub mod supervisor;

pub use config::{
    CONTROL_PERIOD_S, FailsafeAction, FlightConfig, Mode, PositionController, RateEstimator,
};
pub use prearm::{PreArm, PreArmCheck};
pub use sample::{FlightSample, SaturationFlags};
pub use seam::{FlightLoop, Vehicle};
pub use step::{CommandError, FlightController, TickInput};
pub use supervisor::{FailsafeReason, FlightState, StateCommand, TransitionError};
