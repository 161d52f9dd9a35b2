"""The paper's Table I (and the values its text fixes), each defined once.

Every default elsewhere (the dynamics, the env config, the reward, the sonar,
the experts, the learners) imports its value from here; it imports nothing of
``fisher``, so every layer may.  SI units in the names.
"""

# Vehicle and control
V_MAX_MPS = 2.4  # top commanded speed; the action is [v_des, w_des] in [0, V_MAX] x [-W_MAX, W_MAX]
W_MAX_RADPS = 1.0  # top commanded turn rate
DT_S = 0.08  # 12.5 Hz control
AUV_COLLISION_DISTANCE_M = 1.0  # two AUVs closer than this have collided (SPEC.md)
TARGET_SPEED_MPS = 1.2  # scenarios 1-5; G1/G2 draw 0.8 to 1.5 m/s
GENERATED_TARGET_SPEED_MPS = (0.8, 1.5)

# Reward (Section III-D)
D_MIN_M = 12.0  # tracking distance
D_SAFE_M = 8.0  # danger distance to another AUV or an obstacle surface
W1, W2, W3_TIMES_N = -0.25, -0.4, -0.2  # w3 = -0.2 / N
LAMBDA0_PER_AGENT, LAMBDA_MAX_PER_AGENT = 50.0, 52.0  # lambda_0 = 50 N, lambda_max = 52 N

# Sonar (dB; frequency in kHz: the PDF's "1.0 rad/s" is a typo for 10 kHz)
SOURCE_LEVEL_DB = 100.0  # SL
TARGET_STRENGTH_DB = 3.0  # TS
DIRECTIVITY_INDEX_DB = 3.0  # DI
DETECTION_THRESHOLD_DB = 20.0  # DT
NOISE_LEVEL_DB = 30.0  # NL
FREQUENCY_KHZ = 10.0  # f
N_OBSTACLES_OBSERVED = 2  # N_o: observation size 4N + 2 N_o

# Learning
GAMMA = 0.99
LR_SAC = 3e-4  # SAC and MADAC
LR_MAIGDT = 1e-4
GRADIENT_PENALTY = 1.0  # MADAC discriminator
BATCH_SIZE = 256
HIDDEN_UNITS = 128  # the text; Table I prints 256 (configurable)
MLP_LAYERS = 3
CONTEXT_K = 20  # MAIGDT context length
N_DEMONSTRATIONS = 10  # per scenario (50 for the generalisation experiment)
N_TRAINING_SEEDS = 3
