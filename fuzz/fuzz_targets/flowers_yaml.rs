//! flowers.yaml: any text gives a flower list or an error, never a panic; every accepted
//! flower has a finite position and a unique id.
#![no_main]

use flower_visits::core::flowers::parse_flowers;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(list) = parse_flowers(text) {
        let mut ids: Vec<u32> = list.flowers.iter().map(|(id, _, _)| *id).collect();
        assert!(list.flowers.iter().all(|(_, p, _)| p.iter().all(|c| c.is_finite())));
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), list.flowers.len());
        // Scaling to the world frame stays finite for a valid scale.
        for site in list.to_world(2.0) {
            assert!(site.position_m.iter().all(|c| c.is_finite()));
        }
    }
});
