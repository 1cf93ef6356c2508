#!/usr/bin/env python3
"""Adds an exposure control to a copy of the kernel's vivid driver (tests/hil, issue 7).

Stock vivid has no exposure control, so a camera's per-frame exposure read-back cannot be tested
against it. This edits the copy of drivers/media/test-drivers/vivid given as the argument (never
the kernel tree itself; scripts/hil.sh extracts a copy from Debian's linux-source package):

* V4L2_CID_EXPOSURE_ABSOLUTE, 1..200 in its standard 100 us units, default 100 (10 ms);
* the picture follows it: the test pattern's contrast (the gain around black the pattern
  generator applies) becomes contrast_control * exposure / 100, clipped to the generator's 0..255,
  so intensity above black is proportional to exposure up to saturation;
* the module is renamed vivid_exp (the platform driver keeps the name "vivid"), so it cannot be
  mistaken for the kernel's own.

Each edit is anchored on a line the 6.1 driver has; a missing anchor stops with an error naming
it instead of building something else.
"""
import pathlib
import sys


def edit(path, anchor, text, before=False):
    src = path.read_text()
    if anchor not in src:
        sys.exit(f"add_exposure.py: {path.name}: anchor not found: {anchor!r}")
    if text in src:
        return  # already applied
    path.write_text(src.replace(anchor, text + anchor if before else anchor + text, 1))


def main():
    d = pathlib.Path(sys.argv[1])
    core_h, ctrls = d / "vivid-core.h", d / "vivid-ctrls.c"
    edit(core_h, "\tstruct v4l2_ctrl\t\t*contrast;\n",
         "\tstruct v4l2_ctrl\t\t*exposure;\t/* lumaslam HIL: exposure control */\n"
         "\tint\t\t\t\texp_user_contrast;\n"
         "\tint\t\t\t\texp_value;\n")
    edit(ctrls, "/* Video User Controls */\n",
         "/* lumaslam HIL: the pattern's contrast is the user's contrast scaled by exposure. */\n"
         "static void vivid_exp_apply(struct vivid_dev *dev)\n"
         "{\n"
         "\tint c = dev->exp_user_contrast * dev->exp_value / 100;\n"
         "\n"
         "\ttpg_s_contrast(&dev->tpg, clamp(c, 0, 255));\n"
         "}\n\n", before=True)
    edit(ctrls, "\tcase V4L2_CID_CONTRAST:\n\t\ttpg_s_contrast(&dev->tpg, ctrl->val);\n\t\tbreak;\n",
         "\tcase V4L2_CID_EXPOSURE_ABSOLUTE:\n"
         "\t\tdev->exp_value = ctrl->val;\n"
         "\t\tvivid_exp_apply(dev);\n"
         "\t\tbreak;\n")
    src = ctrls.read_text()
    old = "\tcase V4L2_CID_CONTRAST:\n\t\ttpg_s_contrast(&dev->tpg, ctrl->val);\n"
    if old in src:
        ctrls.write_text(src.replace(old, "\tcase V4L2_CID_CONTRAST:\n"
                                          "\t\tdev->exp_user_contrast = ctrl->val;\n"
                                          "\t\tvivid_exp_apply(dev);\n", 1))
    edit(ctrls, "\t\tdev->saturation = v4l2_ctrl_new_std(hdl_user_vid, &vivid_user_vid_ctrl_ops,\n",
         "\t\tdev->exp_user_contrast = 128;\n"
         "\t\tdev->exp_value = 100;\n"
         "\t\tdev->exposure = v4l2_ctrl_new_std(hdl_user_vid, &vivid_user_vid_ctrl_ops,\n"
         "\t\t\tV4L2_CID_EXPOSURE_ABSOLUTE, 1, 200, 1, 100);\n", before=True)
    mk = d / "Makefile"
    text = mk.read_text()
    if "vivid_exp" not in text:
        if "vivid-objs" not in text or "obj-$(CONFIG_VIDEO_VIVID) += vivid.o" not in text:
            sys.exit("add_exposure.py: Makefile: unexpected layout")
        text = text.replace("vivid-objs", "vivid_exp-objs").replace("vivid-$(CONFIG", "vivid_exp-$(CONFIG")
        text = text.replace("obj-$(CONFIG_VIDEO_VIVID) += vivid.o", "obj-m += vivid_exp.o")
        mk.write_text(text)


if __name__ == "__main__":
    main()
