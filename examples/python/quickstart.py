import hydro

s = hydro.Scenario.paper()              # the paper's 2-DOF arm, gains and trajectory
s.sim.duration_s = 10.0                 # attributes mirror the TOML tables and keys
r = hydro.simulate(s, "ppf-rise-nn")    # the closed loop of `hydro run`, in Rust
print(r.t.shape, r.e.shape)             # (K,), (K, 2): time is the first axis
print([j["max_abs_e_late"] for j in r.metrics["joints"]])  # rad, over [T/2, T]

# step by step: the controller and the plant of the same scenario
c, p = hydro.Controller(s, controller="ppf-rise-nn"), hydro.Plant(s)  # or a TOML path
x, ts = p.initial_state(), s.sim.ts_s
q, dq, p1, p2 = x.reshape(4, 2)         # x = [q, dq, P1, P2]
qd, dqd, ddqd, dddqd = p.reference(0.0)
u = c.update(q, dq, p1, p2, qd, dqd, ddqd, dddqd, t=0.0, dt=ts)
x = p.step(0.0, x, u, ts)
print(u, x[:2])
