pub use spherocyl_core::*;
