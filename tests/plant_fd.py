"""Central differences of a plant's outputs with respect to one named input, shared by
the XV-15 physics tests (control signs, stability derivatives, their FD agreement)."""
import numpy as np


def central_difference(plant, x, name, h):
    """(y(x + h e_name) - y(x - h e_name)) / 2h, all outputs, from one batch of two."""
    i = list(plant.input_names).index(name)
    xp, xm = x.copy(), x.copy()
    xp[i] += h
    xm[i] -= h
    yp, ym = plant.evaluate(np.vstack([xp, xm]))
    return (yp - ym) / (2 * h)
