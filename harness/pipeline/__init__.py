"""A cell's image work after capture: preprocessing (OpenCV), reconstruction (pycolmap), the
feature and match statistics, the dense stage, and measurement against the truth.

Layer 6: imports everything below it (it reads render folders), never a sweep.
"""
