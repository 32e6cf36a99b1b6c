"""The product's tools around the voxpose graph: the `voxpose` command (cli), the one definition
of the graph (graph), bring-up without ros2 launch (supervisor), process, live and demo, the bag
player and recorder, the launch file. The benchmarks (voxpose_bench) build on these; nothing here
depends on them."""

# the modules other packages and tests use (the rest: demo, ros_types, the node executables)
__all__ = [
    "bag_recorder",  # recorded_counts, status_message
    "cli",  # the `voxpose` command; callers_paths (shared with `voxpose bench`)
    "graph",  # graph_nodes: the one definition of the graph's nodes
    "graph_run",  # start_graph, drain, wait_for_recorder: a running graph, as process and live drive it
    "live",  # LiveOptions, capture_specs, check_sources, CAPTURE_START_S
    "pacing",  # FrameSets, Pacer, stall_limit: the player paced by the graph
    "params_file",  # training_frames, room_bounds: what a parameters file sets for a node
    "process",  # run_process, check_recording, ProcessError
    "recording",  # frame_set_outcome, describe_outcome, drop_summary: what became of each frame set
    "supervisor",  # Graph, GraphWatcher, NodeSpec, executable
]
