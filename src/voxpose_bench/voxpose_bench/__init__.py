"""Every benchmark (`voxpose bench`, docs/benchmarks.md): the stages' (carving, segmentation,
tracker, generalization) and the graph's (graph_bench with graph_breakdown, compare, soak,
hosts_bench; hosts: the graph across network-namespace hosts). Above everything else, the product's tools included; nothing depends on
it."""

# the modules other packages and tests use (the rest, carving and hosts_bench, run through cli)
__all__ = [
    "cli",  # `voxpose bench`: build_parser, main_bench, main
    "compare",  # `voxpose bench compare`: two `bench graph` runs, the rows that got slower
    "generalization",  # sequence_frames, track_sequence, format_rows (the varied suite)
    "graph_bench",  # bench_videos, run, format_rows
    "graph_breakdown",  # where the graph's time goes: CPU, callbacks, sections, the frame sets' way
    "hosts",  # HostNet, HostLayout, graph_specs, ready_cmd, read_robot
    "segmentation",  # accuracy, codec_round_trip, read_camera_streams, COMPRESSED_PARAMS
    "soak",  # run_soak, format_result
    "tracker",  # carved_frames, tracking_stats, frame_cameras, acquisition_figure
]
