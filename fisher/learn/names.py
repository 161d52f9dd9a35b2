"""Names of the learners, importable without torch (the command line builds its parser from them)."""

# Stage 1, online in sim2: imitation (madac, maidac, gail-ppo) or the env's reward (sac-ctde).
ALGORITHMS = ("madac", "maidac", "sac-ctde", "gail-ppo")

# Stage 2, offline on fixed datasets (``fisher train cql|dt|maigdt --dataset FILE``; fisher.learn.offline).
OFFLINE = ("cql", "dt", "maigdt")

# What MADAC's critics read: each agent's own (s_i, a_i) (Algorithm 1) or the team's (not in the paper).
CRITICS = ("decentralised", "centralised")
