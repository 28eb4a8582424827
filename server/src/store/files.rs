//! The files a point keeps beside the database, under the data directory: its snapshot while it
//! runs (`snapshots/<id>.snap`), and once done its final state (`states/<id>.npz`), its end state
//! for the next point of its chain (`states/<id>.end`) and its final snapshot for an extension
//! (`states/<id>.final`). Each is written atomically by `yieldsweep_core::snapshot::write_file`.

use std::path::{Path as FsPath, PathBuf};

/// Where a point's snapshot is kept.
pub fn snapshot_file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("snapshots").join(format!("{point_id}.snap"))
}

/// Where a point's final state is kept.
pub fn state_file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("states").join(format!("{point_id}.npz"))
}

/// The size of a point's kept final state, if there is one.
pub fn kept(data_dir: &FsPath, point_id: i64) -> Option<u64> {
    size(state_file(data_dir, point_id))
}

/// Where a point's end state is kept for its successors in a chain.
pub fn end_file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("states").join(format!("{point_id}.end"))
}

/// The size of a point's kept end state, if there is one.
pub fn end_state(data_dir: &FsPath, point_id: i64) -> Option<u64> {
    size(end_file(data_dir, point_id))
}

/// Where a point's final snapshot is kept, for a point that extends it.
pub fn final_file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("states").join(format!("{point_id}.final"))
}

/// The size of a point's kept final snapshot, if there is one.
pub fn final_snapshot(data_dir: &FsPath, point_id: i64) -> Option<u64> {
    size(final_file(data_dir, point_id))
}

/// The size of a kept file, if there is one.
fn size(path: PathBuf) -> Option<u64> {
    std::fs::metadata(path).ok().map(|m| m.len())
}

/// Removes the end states of `points` once no successor waits for them (after the transaction
/// that said so); a file that will not go is logged, not an error of the request.
pub fn forget_end_states(data_dir: &FsPath, points: impl IntoIterator<Item = i64>) {
    for point_id in points {
        match std::fs::remove_file(end_file(data_dir, point_id)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                tracing::error!(point_id, error = %e, "removing an end state");
            }
            _ => {}
        }
    }
}
