"""The LunarLander learner of the PyTorch references, shared by `qe_dagger_lunar_lander.py` and `nets.py`.

An MLP 8-16-16-16-4 with ReLU and MC dropout 0.05 on the inputs of the layers after the first,
PyTorch's default init: the net `data/experiments/lunar-lander` defines for qe-dagger.
"""

import torch


class LunarNet(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.layers = torch.nn.ModuleList(
            [torch.nn.Linear(8, 16), torch.nn.Linear(16, 16), torch.nn.Linear(16, 16), torch.nn.Linear(16, 4)]
        )

    def forward(self, x, dropout):
        for i, layer in enumerate(self.layers):
            if i > 0:
                x = torch.nn.functional.dropout(x, 0.05, training=dropout)
            x = layer(x)
            if i < len(self.layers) - 1:
                x = torch.relu(x)
        return x
