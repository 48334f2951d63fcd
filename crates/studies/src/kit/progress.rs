//! Progress of a study: the workspace's one observer (gyrowheel-io's [`Observer`],
//! also named [`Progress`] here, the name the studies have used). The studies never
//! print; `cargo xtask` renders these calls as progress bars; tests pass [`Silent`].
//!
//! A study reports to any observer; one that counts the steps of a campaign:
//!
//! ```
//! use gyrowheel_dynamics::Unit;
//! use gyrowheel_ratetable::{CampaignSettings, Grid, GridPoint};
//! use gyrowheel_studies::kit::progress::Progress;
//! use gyrowheel_studies::kit::recipe::campaign;
//! use std::sync::atomic::{AtomicU64, Ordering};
//!
//! #[derive(Default)]
//! struct Count { len: AtomicU64, done: AtomicU64 }
//! impl Progress for Count {
//!     fn start(&self, _stage: &str, len: u64) { self.len.store(len, Ordering::Relaxed); }
//!     fn inc(&self, n: u64) { self.done.fetch_add(n, Ordering::Relaxed); }
//! }
//! let points = vec![
//!     GridPoint { phi_x: 0.0, phi_y: 0.0, omega_s: 157.08 },
//!     GridPoint { phi_x: 0.02, phi_y: 0.01, omega_s: 150.0 },
//! ];
//! let count = Count::default();
//! let r = campaign(&Unit::design(), &Grid::Points(points), &CampaignSettings::default(), &count).unwrap();
//! assert_eq!(r.fits.len(), 2);
//! assert_eq!(count.len.load(Ordering::Relaxed), 2);
//! assert_eq!(count.done.load(Ordering::Relaxed), 2);
//! ```
pub use gyrowheel_io::observe::{Observer, Observer as Progress, Silent};
