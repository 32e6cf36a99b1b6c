"""Evaluation against ground truth: the contract's metrics, `voxpose eval`, and figures of labelled
voxels and the fitted model. Used by the product (`voxpose eval`, `voxpose demo`'s report) and by
the benchmarks; it depends on neither."""

# the modules other packages and tests use (all of them)
__all__ = [
    "evaluate",  # `voxpose eval`: evaluate(pred, truth), format_table, plot_errors, pose_joints, main_eval
    "figures",  # labelled_voxels_figure, draw_labelled, PART_COLOURS, SKELETON
    "metrics",  # evaluate_poses, pcp_frame, silhouette_f1, f1_score, voxel_iou, joint_array
    "reference",  # `voxpose eval --reference`: evaluate_reference (a real recording against a TRC)
    "report",  # the report's data: report_data(Sources), FIT_COLOUR
    "report_page",  # `voxpose report`: the self-contained HTML page, write_report, sources_of, main_report
    "targets",  # the targets, defined once, and the verdicts against them
    "trc",  # read_trc, TRC_JOINTS (TRC files of reference joints)
]
