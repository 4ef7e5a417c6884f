<!-- The renderer benchmark's second scene (benchmarks/render_bench.py): Mitsuba's
     material-preview geometry lit by one area light, the shell a rough dielectric
     (GGX, α 0.15, η 1.5) over a rough gold core, on the checkerboard backdrop.
     `mesh` is the path of matpreview.serialized (../shared/data/scenes/matpreview). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="480"/>
    <default name="height" value="360"/>
    <default name="max_depth" value="12"/>
    <default name="mesh" value="matpreview.serialized"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <string name="fov_axis" value="smaller"/>
        <float name="fov" value="28.8415"/>
        <transform name="to_world">
            <lookat target="3.04072, -2.85176, 2.80939"
                    origin="3.69558, -3.46243, 3.25463"
                    up="-0.317366, 0.312466, 0.895346"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <texture type="checkerboard" id="checks">
        <rgb name="color0" value="0.4"/>
        <rgb name="color1" value="0.2"/>
        <transform name="to_uv">
            <scale x="8" y="8"/>
        </transform>
    </texture>

    <shape type="serialized">
        <string name="filename" value="$mesh"/>
        <integer name="shape_index" value="0"/>
        <transform name="to_world">
            <rotate z="1" angle="-4.3"/>
            <matrix value="3.38818 -4.06354 0 -1.74958 4.06354 3.38818 0 1.43683 0 0 5.29076 -0.0120714 0 0 0 1"/>
        </transform>
        <bsdf type="diffuse">
            <ref name="reflectance" id="checks"/>
        </bsdf>
    </shape>

    <shape type="serialized">
        <string name="filename" value="$mesh"/>
        <integer name="shape_index" value="1"/>
        <transform name="to_world">
            <matrix value="1 0 0 0 0 1 0 0 0 0 1 0.0252155 0 0 0 1"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
        </bsdf>
    </shape>

    <shape type="serialized">
        <string name="filename" value="$mesh"/>
        <integer name="shape_index" value="2"/>
        <transform name="to_world">
            <matrix value="0.614046 0.614047 0 -1.78814e-07 -0.614047 0.614046 0 2.08616e-07 0 0 0.868393 1.02569 0 0 0 1"/>
            <translate z="0.01"/>
        </transform>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="1.2"/>
            <lookat origin="-1, -2, 4.5" target="0, 0, 0.8" up="0, 0, 1"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="12"/>
        </emitter>
    </shape>
</scene>
