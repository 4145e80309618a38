//! Launch YAML: any text, loaded as the top launch file with an in-memory file system
//! (includes of other files do not exist), gives a plan or an error, never a panic.
//! Every node of an accepted plan has a valid name and namespace.
#![no_main]

use beeline_runtime::launch::{validate_namespace, validate_node_name, LaunchEnvironment, LaunchPlan};
use libfuzzer_sys::fuzz_target;
use std::path::{Path, PathBuf};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let top = Path::new("/launch/top.launch.yaml");
    let read_file = |p: &Path| {
        if p == top {
            Ok(text.to_owned())
        } else {
            Err(std::io::Error::from(std::io::ErrorKind::NotFound))
        }
    };
    let env = |name: &str| (name == "BEELINE_FUZZ").then(|| "1".to_owned());
    let package_share = |pkg: &str| (pkg == "beeline").then(|| PathBuf::from("/share/beeline"));
    let args = [("session".to_owned(), "/data/session.yaml".to_owned())];
    let world = LaunchEnvironment {
        args: &args,
        env: &env,
        package_share: &package_share,
        read_file: &read_file,
    };
    if let Ok(plan) = LaunchPlan::load_with(top, &world) {
        for node in &plan.nodes {
            assert!(validate_node_name(&node.name).is_ok(), "{node:?}");
            assert!(validate_namespace(&node.namespace).is_ok(), "{node:?}");
            let _ = node.to_ros_args();
        }
    }
});
