import time
from fuzzytrack.sim.families import load_spec
from fuzzytrack.analysis.experiments import evaluate, controllers_from_names
spec=load_spec()
ctl=controllers_from_names(['crisp','fuzzy','fuzzy-fixed'])
for ex,w in [('local',1),('local',2)]:
    t=time.perf_counter()
    r=evaluate(spec, split='test', seeds=20, controllers=ctl, executor=ex, workers=w, progress=False)
    print(ex, w, len(r.rows), r.chunks, f'{time.perf_counter()-t:.1f}s', r.simulated_s)
print(r.rows[0])
