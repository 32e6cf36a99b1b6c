"""A TensorFlow Lite model run with LiteRT (`ai-edge-litert`): one thread, the XNNPACK CPU
delegate LiteRT applies by default. The model files come from `voxpose setup`
(ros2_ws/tools/fetch_models.py puts them in <venv>/share/voxpose_models/); nothing is downloaded
at run time."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

SETUP_HINT = "run `./ros2_ws/voxpose setup`, which extracts it from the pinned mediapipe wheel"


class ModelFileError(RuntimeError):
    """A model file that is missing, unreadable, or not the model expected."""


def models_dir() -> Path:
    """$VOXPOSE_MODELS_DIR, else <sys.prefix>/share/voxpose_models (where setup puts the models)."""
    d = os.environ.get("VOXPOSE_MODELS_DIR")
    return Path(d) if d else Path(sys.prefix) / "share" / "voxpose_models"


class TfliteModel:
    """One .tflite model with a single float input; run(x) gives its outputs by shape."""

    def __init__(self, path: str | Path, input_shape: tuple[int, ...], output_shapes: list[tuple[int, ...]],
                 num_threads: int = 1) -> None:
        """Loads the model and checks its input and output shapes (ModelFileError otherwise)."""
        self.path = Path(path)
        if not self.path.is_file():
            raise ModelFileError(f"model file {self.path} not found ({SETUP_HINT})")
        try:
            from ai_edge_litert.interpreter import Interpreter
        except ImportError as exc:  # the environment predates the dependency
            raise ModelFileError(f"cannot load {self.path}: ai-edge-litert is not installed ({SETUP_HINT})") from exc
        try:
            self.interpreter = Interpreter(model_path=str(self.path), num_threads=num_threads)
            self.interpreter.allocate_tensors()
        except (ValueError, RuntimeError) as exc:
            raise ModelFileError(f"model file {self.path} is not a readable TFLite model ({SETUP_HINT}): "
                                 f"{''.join(str(exc).strip().splitlines()[-1:])}") from exc
        inputs = self.interpreter.get_input_details()
        outputs = self.interpreter.get_output_details()
        got_in = tuple(int(v) for v in inputs[0]["shape"])
        got_out = sorted(tuple(int(v) for v in d["shape"]) for d in outputs)
        if len(inputs) != 1 or got_in != tuple(input_shape) or got_out != sorted(output_shapes):
            raise ModelFileError(f"model file {self.path} is not the expected model: input {got_in}, outputs "
                                 f"{got_out} (want {tuple(input_shape)}, {sorted(output_shapes)}; {SETUP_HINT})")
        self.input_index = int(inputs[0]["index"])
        by_shape = {tuple(int(v) for v in d["shape"]): int(d["index"]) for d in outputs}
        self.output_indices = [by_shape[tuple(s)] for s in output_shapes]

    def run(self, x: np.ndarray) -> list[np.ndarray]:
        """The outputs for input x, in the order of `output_shapes` at construction."""
        self.interpreter.set_tensor(self.input_index, np.ascontiguousarray(x, dtype=np.float32))
        self.interpreter.invoke()
        return [self.interpreter.get_tensor(i) for i in self.output_indices]
