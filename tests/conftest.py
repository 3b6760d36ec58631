import os

import matplotlib
import torch

matplotlib.use("Agg")
torch.set_num_threads(min(2, os.cpu_count() or 1))
