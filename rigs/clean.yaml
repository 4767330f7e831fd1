# The clean rig: the harness's synthetic rig as it was before rigs existed. A pinhole-sharp,
# distortion-free camera at 230 mm with a 30-degree field of view, one lamp just above the lens,
# a white backdrop on three sides, a Lambertian subject with a printed speckle, and a sensor
# with only shot and read noise. A sweep without `rig:` runs on it, and its cells keep the keys
# (and the numbers) they had before `rig:` existed. Every option at its default, so this file
# names none; see the README's table of options for them.
description: today's synthetic rig (every option at its default)
