"""Print the scalars of a run directory's TensorBoard event files as JSON, read with
TensorBoard's own reader: {tag: [[step, value], ...]}. Used by the tests."""
import json
import sys

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

acc = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0})
acc.Reload()
print(json.dumps({tag: [[e.step, e.value] for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}))
