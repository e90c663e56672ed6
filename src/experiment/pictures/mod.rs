//! What people look at: learning-curve and weight plots (`plot`), camera pictures, contact
//! sheets and GIFs (`render`), evaluation recordings (`recording`) and their captions
//! (`caption`).

pub mod caption;
pub mod plot;
pub mod recording;
pub mod render;
