//! magevo's file formats and everything people look at.
//!
//! - [`files`]: run-directory records (read and write) and atomic file writes.
//! - [`plot`]: the figures (PNG + SVG).
//! - [`anim`]: the side-view animation (GIF, plus MP4 when `ffmpeg` is on PATH).
//! - [`vtk`]: VTK XML particle series for ParaView.
//! - [`html`]: the self-contained HTML report ([`build_report`]).
//!
//! This crate knows nothing of physics or optimization: it takes plain data.

pub mod anim;
pub mod files;
pub mod html;
pub mod plot;
pub mod vtk;

pub use html::{build_report, default_out_dir, GroupSummary, ReportError, ReportSummary};
