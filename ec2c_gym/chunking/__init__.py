"""Chunked execution under inference latency, the Python side of ``rust/chunking.rs``.

* :mod:`.runner`: :class:`ChunkRunner` drives one env with a chunk policy through the compiled
  executor (sync, naive async, temporal ensembling, inpainting) and reports each episode;
* :mod:`.vector_runner`: :class:`VectorChunkRunner`, the same over the vector env's rows;
* :mod:`.planner`: :class:`OperatorChunkPolicy`, a scripted operator planned on a fork of the
  env and executed as a chunk policy (the chunked ceilings and latency studies), and the
  observation-only expert;
* :mod:`.demonstrator`: :class:`ExpertDemonstrator`, that expert as a recording's operator.
"""

from ec2c_gym.chunking.planner import OperatorChunkPolicy, operator_chunk_runner, run_cell
from ec2c_gym.chunking.report import ChunkTrace, EpisodeReport
from ec2c_gym.chunking.runner import MODES, ChunkRunner
from ec2c_gym.chunking.vector_runner import VectorChunkRunner

__all__ = [
    "MODES",
    "ChunkRunner",
    "ChunkTrace",
    "EpisodeReport",
    "OperatorChunkPolicy",
    "VectorChunkRunner",
    "operator_chunk_runner",
    "run_cell",
]
