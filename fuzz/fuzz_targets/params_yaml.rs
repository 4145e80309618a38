//! ROS 2 parameter files: any text gives the sections or an error, never a panic; every
//! parameter of a node renders as `-p name:=value` text that parses back to a value
//! rendering the same (what `beeline launch` relies on to pass parameters to nodes).
#![no_main]

use beeline_runtime::params::{ParamValue, ParamsFile};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(file) = ParamsFile::parse(text, Path::new("params.yaml")) else {
        return;
    };
    for node in ["/node", "/left/marker_detector", "/a/b/c"] {
        let params = file.params_for(node);
        for (name, value) in params.iter() {
            let arg = value.to_arg_string();
            let back = ParamValue::parse(name, &arg)
                .unwrap_or_else(|e| panic!("{name}:={arg} does not parse back: {e}"));
            assert_eq!(back.to_arg_string(), arg, "{name}: {value:?} -> {back:?}");
        }
    }
});
