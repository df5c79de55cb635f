import hydro

s = hydro.Scenario.paper()              # the paper's 2-DOF arm, gains and trajectory
s.sim.duration_s = 10.0                 # attributes mirror the TOML tables and keys
r = hydro.simulate(s, "ppf-rise-nn")    # the closed loop of `hydro run`, in Rust
print(r.t.shape, r.e.shape)             # (K,), (K, 2): time is the first axis
print([j["max_abs_e_late"] for j in r.metrics["joints"]])  # rad, over [T/2, T]

# step by step: the controller and the plant of the same scenario
c, p = hydro.Controller(s), hydro.Plant(s)
x, ts = p.initial_state(), s.sim.ts_s
u = c.update(*x.reshape(4, 2), *p.reference(0.0), t=0.0, dt=ts)
x = p.step(0.0, x, u, ts)
print(u, x[:2])
