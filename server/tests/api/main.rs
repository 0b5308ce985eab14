//! The HTTP API through `app().oneshot()`, one module per resource: uploads
//! (validation, idempotence, nothing left behind), the fit job lifecycle, events,
//! cancellation, queue limits, the library's versions and ETags, highlights, previews,
//! and requeue after a restart.

use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use brdf::analytic::{AnalyticModel, Brdf};
use proto::{Job, JobState, Material, MaterialSummary, MeasurementInfo};
use server::store::{SqlStore, Store};
use server::{AppState, Config};

#[path = "../common/mod.rs"]
mod common;
use common::*;

mod exports;
mod highlights;
mod jobs;
mod listing;
mod materials;
mod measurements;
mod previews;
