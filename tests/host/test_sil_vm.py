"""Bus selection and the VM command line (no boot here; the boot is in test_sil_scenarios)."""

import shlex

import pytest

from flexarm.sil import vm


def fake_iface(root, name, kind, up):
    d = root / name
    d.mkdir()
    (d / "type").write_text(f"{kind}\n")
    (d / "flags").write_text(f"{0x1003 if up else 0x1002:#x}\n")


def test_only_up_can_interfaces_count(tmp_path):
    fake_iface(tmp_path, "eth0", 1, True)            # ARPHRD_ETHER
    fake_iface(tmp_path, "can0", vm.ARPHRD_CAN, False)
    fake_iface(tmp_path, "vcan1", vm.ARPHRD_CAN, True)
    assert vm.can_interfaces(tmp_path) == ["vcan1"]
    assert vm.native_interface(None, tmp_path) is None          # neither vcan0 nor can0 is up
    assert vm.native_interface("vcan1", tmp_path) == "vcan1"
    assert vm.native_interface("eth0", tmp_path) is None


def test_preferred_order_is_vcan0_then_can0(tmp_path):
    fake_iface(tmp_path, "can0", vm.ARPHRD_CAN, True)
    assert vm.native_interface(None, tmp_path) == "can0"
    fake_iface(tmp_path, "vcan0", vm.ARPHRD_CAN, True)
    assert vm.native_interface(None, tmp_path) == "vcan0"


def test_newest_kernel_is_chosen(tmp_path):
    for v in ("6.1.0-9-amd64", "6.1.0-58-amd64", "5.10.0-30-amd64"):
        (tmp_path / f"vmlinuz-{v}").write_text("")
    assert vm.kernel_image(tmp_path).name == "vmlinuz-6.1.0-58-amd64"
    with pytest.raises(FileNotFoundError):
        vm.kernel_image(tmp_path / "empty")


def test_guest_script_quotes_the_command_and_forces_tcg(tmp_path):
    cmd = ["python", "-c", "print('a b; rm -rf /')"]
    script = vm.guest_script(cmd)
    assert script.startswith("modprobe vcan && ip link add dev vcan0 type vcan")
    # the command survives the shell intact: splitting the script gives back the argv
    assert shlex.split(script.split("&& exec ", 1)[1]) == cmd
    argv = vm.vng_command(cmd, tmp_path, tmp_path, cpus=1, memory="512M", kernel=tmp_path / "k")
    assert "--disable-kvm" in argv
    assert argv[argv.index("--rwdir") + 1] == str(tmp_path)
    assert argv[argv.index("--memory") + 1] == "512M"
