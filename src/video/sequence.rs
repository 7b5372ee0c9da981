//! Imported image sequences with landmark files (in progress).
