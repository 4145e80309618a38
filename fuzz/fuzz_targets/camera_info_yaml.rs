//! camera_info YAML: any text gives a calibration or an error, never a panic; a parsed
//! calibration written back parses to the same calibration.
#![no_main]

use beeline_calib::CameraCalibration;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(calibration) = CameraCalibration::from_yaml(text, "fuzz.yaml") {
        let written = calibration.to_yaml();
        let again = CameraCalibration::from_yaml(&written, "written.yaml")
            .unwrap_or_else(|e| panic!("written calibration does not parse: {e}\n{written}"));
        assert_eq!(again, calibration, "{written}");
    }
});
