# The whole pipeline live: every node of pipeline.launch.yaml as its own process over
# DDS, and a recorder of every topic.
#
#   beeline launch launch_yaml/live.launch.yaml session:=SESSION.yaml out:=DIR [speed:=X]
#
# `session:=` is expanded by `beeline launch` (not by this file): it loads the session as
# `beeline run` does and passes pipeline.launch.yaml its arguments (RAW recordings,
# camera_info, COLMAP model and images, flowers, measurement_offset_ns). When the graph
# has finished, the launcher writes the result files of `beeline run` into DIR from the
# recorder's bag (DIR/recording/). `speed` is handed to every node as `--speed` (the
# drivers pace their stamps at speed × real time), `input_backlog_max_bytes` as
# `--input-backlog-max-bytes`, `ack_give_up_ms` as `--ack-give-up-ms`. The recorder
# below has no `topics`:
# the launcher gives it every topic the other nodes publish, with their types and QoS.
launch:
- arg: {name: session, default: "", description: "the session file (expanded by beeline launch)"}
- arg: {name: out, description: "the result directory (the recorder writes out/recording)"}
- arg: {name: speed, default: "1.0", description: "drivers publish at speed × real time (0: as fast as possible)"}
- arg: {name: input_backlog_max_bytes, default: "268435456", description: "per node: bytes of received samples held before new data samples are dropped and counted per topic (>= 1048576)"}
- arg: {name: ack_give_up_ms, default: "20000", description: "per node: a writer whose readers acknowledge nothing for this long writes on without waiting (a killed reader stays matched for its 50 s lease; >= 2000)"}
- arg: {name: flush_period_ms, default: "1000.0", description: "stamp time between the recorder's chunk flushes"}
- include: {file: "$(dirname)/pipeline.launch.yaml"}
- node:
    pkg: beeline_runtime
    exec: recorder
    name: recorder
    param:
    - {name: bag_dir, value: "$(var out)/recording"}
    - {name: flush_period_ms, value: "$(var flush_period_ms)"}
